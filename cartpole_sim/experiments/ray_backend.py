"""The sweep's Ray backend: cells on the nodes of a Ray cluster that share nothing but the network.

A node needs this package (with its shipped controllers, policies and CNNs), ROS 2 Jazzy and
Ray installed, and the head's address (docs/cluster.md). Nothing else is assumed: not the
driver's filesystem, not its code. Each cell is one Ray task (``run_on_node``) that, on the
node it lands on:

1. computes the cell's provenance from the node's *own* code and shipped files and compares it
   with the driver's; a difference raises ``ProvenanceMismatch`` naming the node and the
   differing files (a node with other code would otherwise store records labelled with the
   driver's provenance). It is not retried;
2. runs the cell's graph (sweep.run_cell) with its bag in a scratch directory of the node
   (``$CARTPOLE_SCRATCH``, else the node's temp directory), on a ROS_DOMAIN_ID from the node's
   own host locks (runtime/domains.py). The graphs discover only on their own host
   (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, runtime/node_table.py), so per-host locks already
   are the cluster-wide allocator: two sweeps that put cells on one node never share an id, and
   cells on different hosts cannot hear each other whatever their ids;
3. reports its running steps to the driver's ``Inbox`` actor about once a second;
4. sends the bag's files to the Inbox in chunks of CHUNK_BYTES (each a Ray object), which
   writes them under the driver's bag root, checks every file's SHA-256 and only then moves the
   bag into place; the record names that driver-side path and the node it ran on, and the
   node's copy is removed.

The Inbox actor is pinned to the driver's node (NodeAffinitySchedulingStrategy). Each task asks
Ray for the resources of its cell (sweep.cell_resources). A task that fails for its own reason
(a GraphError, a bag that disagrees with the sim: CellFailed, with the tail of its nodes' output)
or on a node that dies is rerun by Ray, on any node, up to MAX_RETRIES times; then it is recorded
as failed with its error and log. A cell is stored
once, by key, whichever attempt finished it.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import socket
import tempfile
import threading
import uuid

from cartpole_sim.experiments.sweep import Cell, cell_resources, provenance, read_progress, run_cell

CHUNK_BYTES = 16 << 20  # a bag travels as Ray objects of at most this many bytes
# Reruns of a cell, whether it failed for its own reason (a GraphError or another RuntimeError:
# Ray's retry_exceptions) or its node or worker died (Ray's system retries): one budget in Ray.
MAX_RETRIES = 2
SCRATCH_ENV = "CARTPOLE_SCRATCH"  # a node's directory for the bags in flight


LOG_TAIL_CHARS = 4000  # of the nodes' output, kept with a failed cell's error


class CellFailed(RuntimeError):
    """A cell's graph failed on a node; the message ends with the tail of the nodes' output."""


class ProvenanceMismatch(ValueError):
    """A node's code or shipped files differ from the driver's: its results would be mislabelled."""


def node_label() -> str:
    """'<host>/<first 8 hex digits of the Ray node id>' of the node this runs on."""
    import ray

    return f"{socket.gethostname()}/{ray.get_runtime_context().get_node_id()[:8]}"


def provenance_differences(expected: dict, local: dict) -> list[str]:
    """What differs between the driver's provenance of a cell and a node's, one line per item:
    the code digest, and each shipped file by name ('missing' where a side lacks it)."""
    out = []
    if expected.get("code") != local.get("code"):
        out.append(f"code: driver {expected.get('code')}, node {local.get('code')}")
    want, have = expected.get("inputs", {}), local.get("inputs", {})
    for name in sorted(set(want) | set(have)):
        if want.get(name) != have.get(name):
            out.append(f"{name}: driver {want.get(name, 'missing')}, node {have.get(name, 'missing')}")
    return out


def check_provenance(key: str, expected: dict, local: dict, node: str) -> None:
    """Raise ProvenanceMismatch naming the node and the differing files if they differ."""
    diffs = provenance_differences(expected, local)
    if diffs:
        raise ProvenanceMismatch(f"node {node} refuses cell {key}: its code or shipped files differ "
                                 f"from the driver's: " + "; ".join(diffs))


def file_sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def bag_files(bag_dir: str) -> dict[str, str]:
    """{path relative to the bag directory: SHA-256} of every file of a bag."""
    out = {}
    for base, _, names in os.walk(bag_dir):
        for n in names:
            full = os.path.join(base, n)
            out[os.path.relpath(full, bag_dir)] = file_sha256(full)
    return out


class Inbox:
    """The driver's side of a Ray sweep (a plain class; ``ray.remote`` makes it an actor):
    receives the bags in chunks and writes them under `bag_root`, and keeps the running cells'
    steps for the driver's progress bar."""

    def __init__(self, bag_root: str) -> None:
        self.bag_root = os.path.abspath(bag_root)
        self.incoming = os.path.join(self.bag_root, ".incoming")
        self.running: dict[str, tuple[str, int]] = {}  # cell key -> (node, steps so far)

    def progress(self, key: str, node: str, steps: int) -> None:
        self.running[key] = (node, int(steps))

    def running_steps(self) -> dict[str, tuple[str, int]]:
        return dict(self.running)

    def write(self, transfer: str, rel: str, offset: int, data: bytes) -> None:
        """Write `data` at `offset` of file `rel` of transfer `transfer` (a bag in flight)."""
        path = os.path.join(self.incoming, transfer, rel)
        if os.path.relpath(path, os.path.join(self.incoming, transfer)).startswith(".."):
            raise ValueError(f"bag file {rel!r} leaves its bag")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "r+b" if offset else "wb") as f:
            f.seek(offset)
            f.write(data)

    def commit(self, transfer: str, key: str, files: dict[str, str]) -> str:
        """Check the transfer's files against their SHA-256 `files` and move it to BAG_ROOT/<key>
        (replacing an older bag of the cell); returns that path. Raises ValueError on a mismatch."""
        src = os.path.join(self.incoming, transfer)
        got = bag_files(src) if os.path.isdir(src) else {}
        if got != files:
            bad = sorted(n for n in set(got) | set(files) if got.get(n) != files.get(n))
            shutil.rmtree(src, ignore_errors=True)
            raise ValueError(f"bag of {key} arrived damaged or incomplete: {bad}")
        dst = os.path.join(self.bag_root, key)
        if os.path.exists(dst):
            shutil.rmtree(dst)
        os.replace(src, dst)
        self.running.pop(key, None)
        return dst


def ship_bag(inbox, key: str, bag_dir: str, chunk_bytes: int = CHUNK_BYTES) -> str:
    """Send the bag at `bag_dir` to the driver's `inbox` actor, one chunk at a time (so a node
    holds at most one chunk in flight); returns the driver-side path."""
    import ray

    transfer = f"{key}-{uuid.uuid4().hex[:8]}"
    files = bag_files(bag_dir)
    for rel in sorted(files):
        with open(os.path.join(bag_dir, rel), "rb") as f:
            offset, data = 0, f.read(chunk_bytes)
            while True:  # an empty file still gets its one (empty) write
                ray.get(inbox.write.remote(transfer, rel, offset, data))
                offset += len(data)
                data = f.read(chunk_bytes)
                if not data:
                    break
    return ray.get(inbox.commit.remote(transfer, key, files))


def run_on_node(cell: Cell, expected: dict, bag_images: bool, timeout_s: float | None, inbox) -> dict:
    """The Ray task of one cell (see the module docstring); returns its record, whose ``bag`` is
    the driver-side path and ``node`` the node that ran it."""
    node = node_label()
    local = provenance(cell)
    check_provenance(cell.key, expected, local, node)
    scratch = tempfile.mkdtemp(prefix="cartpole_cell_", dir=os.environ.get(SCRATCH_ENV) or None)
    progress_path = os.path.join(scratch, "progress.json")
    done = threading.Event()

    def report() -> None:
        while not done.wait(1.0):
            inbox.progress.remote(cell.key, node, read_progress(progress_path))

    reporter = threading.Thread(target=report, daemon=True)
    reporter.start()
    log_path = os.path.join(scratch, "nodes.log")
    try:
        try:
            with open(log_path, "w") as log:
                rec = run_cell(cell, os.path.join(scratch, "bags"), None, bag_images, timeout_s, progress_path,
                               local, log=log)
        except Exception as e:
            with open(log_path, errors="replace") as f:
                tail = f.read()[-LOG_TAIL_CHARS:]
            raise CellFailed(f"cell {cell.key} failed on node {node}: {type(e).__name__}: {e}\n"
                             f"--- the last {LOG_TAIL_CHARS} characters of its nodes' output ---\n{tail}") from e
        bag = ship_bag(inbox, cell.key, rec["bag"])
    finally:
        done.set()
        reporter.join()
        shutil.rmtree(scratch, ignore_errors=True)
    return {**rec, "bag": bag, "node": node}


def run_ray(runs: list[tuple[Cell, dict]], bag_root: str, address: str | None, bag_images: bool,
            timeout_s: float | None, finished, failed, on_running) -> None:
    """Run (cell, driver provenance) pairs as Ray tasks on the cluster at `address` (None: a
    local Ray instance; "auto": a running one). finished(record) for each stored cell,
    failed(cell, error text) for each that failed after its retries, on_running(steps) about once
    a second with the steps of the cells in flight. Ctrl-C cancels the tasks in flight; every
    finished cell has been passed to finished() by then."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    pending: dict = {}
    try:
        here = ray.get_runtime_context().get_node_id()
        inbox = ray.remote(Inbox).options(
            num_cpus=0, max_concurrency=8,
            scheduling_strategy=NodeAffinitySchedulingStrategy(node_id=here, soft=False)).remote(bag_root)
        task = ray.remote(run_on_node)
        for cell, expected in runs:
            ref = task.options(**cell_resources(cell), max_retries=MAX_RETRIES,
                               retry_exceptions=[RuntimeError]).remote(cell, expected, bag_images, timeout_s, inbox)
            pending[ref] = cell
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                cell = pending.pop(ref)
                try:
                    finished(ray.get(ref))
                except ray.exceptions.RayError as e:
                    # a task's own exception, without Ray's traceback decoration
                    failed(cell, str(getattr(e, "cause", None) or e))
            running = ray.get(inbox.running_steps.remote())
            in_flight = {c.key for c in pending.values()}
            on_running(sum(steps for key, (_, steps) in running.items() if key in in_flight))
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()
