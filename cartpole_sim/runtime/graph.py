"""Start the cartpole graph as separate OS processes, wait for its episodes, stop it.

One sim node, one perception node (when the controller reads /cartpole/fixation) and one
controller node (with ``bag``, a recorder; with ``live``, a live view serving the graph to
Foxglove on ws://127.0.0.1:<live_port>), each ``python -m <module> --ros-args -p ...``, on a ROS_DOMAIN_ID of its own with discovery
limited to this host. Every child gets SIGTERM when the parent dies (Linux PR_SET_PDEATHSIG),
so none outlives the launcher, even one killed with SIGKILL.

Two graphs on one host never meet:
- the domain id is held exclusively for the graph's life (domains.py: a lock per id, handed
  to every node, released by the kernel when the last of them exits); without an id the graph
  takes a free one, an id another graph holds is refused at once (DomainInUse);
- the sim refuses to start if its domain already has nodes under the graph's names
  (foreign_nodes.py: a graph started by hand or by another user, which no lock shows);
- every node acts only on messages of its run (run_identity.py: the run id in every frame
  id); what it drops is counted in the summary's ``foreign_messages``.
``shared_domain`` skips the first two, for graphs put on one domain on purpose.
"""
from __future__ import annotations

import ctypes
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time

from cartpole_sim.runtime.domains import DomainLease, DomainTaken, acquire
from cartpole_sim.runtime.foreign_nodes import FOREIGN_NODES_EXIT
from cartpole_sim.runtime.ports import check_port_free
from cartpole_sim.runtime.run_identity import new_run_id

# What the graph is (its nodes, their commands and parameters), named here too: the launcher's
# public names (scripts and the tests import them from here; the launch file reads node_table).
from cartpole_sim.runtime.node_table import CONTROLLERS, GraphError, GraphSpec, graph_env, node_commands  # noqa: F401

# Every run's scratch files (the nodes' summaries and counters) live in WORK_ROOT/<pid>_<random>/,
# removed when the run ends; a run whose launcher was SIGKILLed leaves its directory behind, and
# the next run_graph removes every directory whose launcher pid no longer lives.
WORK_ROOT = os.path.join(tempfile.gettempdir(), "cartpole_graph")


class DomainInUse(GraphError):
    """The graph's ROS domain holds another graph: its id is locked by another live launcher
    (``taken``: the DomainTaken with the holder and a free id), or the sim found nodes of
    another graph there at start-up (``foreign_nodes``: {node name: how many too many})."""

    def __init__(self, message: str, domain_id: int | None, taken: DomainTaken | None = None,
                 foreign_nodes: dict | None = None) -> None:
        super().__init__(message)
        self.domain_id, self.taken, self.foreign_nodes = domain_id, taken, foreign_nodes or {}


class Interrupt(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived (see ``raise_on_signals``)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class GraphInterrupted(KeyboardInterrupt):
    """run_graph was stopped by a signal; every node was stopped first. ``result`` is the sim's
    summary of the episodes it finished (None if it wrote none), with ``interrupted: true``."""

    def __init__(self, signum: int, result: dict | None) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum, self.result = signum, result


def raise_on_signals() -> None:
    """Make SIGINT and SIGTERM raise ``Interrupt`` in the main thread (for scripts), whatever
    disposition the process inherited (a background job of a shell ignores SIGINT)."""
    def handler(signum, frame):
        raise Interrupt(signum)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)


def _child_setup(rt_priority: int):
    launcher = os.getpid()

    def setup() -> None:  # runs in the child between fork and exec
        PR_SET_PDEATHSIG = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != launcher:  # the launcher died before prctl: no signal will come
            os._exit(1)
        if rt_priority > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt_priority))
            except OSError:
                pass  # not permitted: the sim reports its scheduler in the summary
    return setup


def stop(procs: dict[str, subprocess.Popen], grace_s: float = 20.0) -> None:
    """SIGTERM every live child, then SIGKILL what is left after grace_s (a recorder needs
    the time to drain its queue and close its bag)."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for p in procs.values():
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def sweep_orphaned_workdirs(root: str = WORK_ROOT) -> list[str]:
    """Remove the scratch directories of runs whose launcher process is gone; returns them."""
    removed = []
    for name in os.listdir(root) if os.path.isdir(root) else []:
        pid = name.split("_", 1)[0]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
            continue  # its launcher still runs
        except ProcessLookupError:
            pass
        except PermissionError:
            continue  # another user's live process
        shutil.rmtree(os.path.join(root, name), ignore_errors=True)
        removed.append(name)
    return removed


def hold_domain(spec: GraphSpec, run_id: str) -> DomainLease | None:
    """The spec's domain, held for this run (None with shared_domain: joined, not held)."""
    if spec.shared_domain:
        if spec.domain_id is None:
            raise GraphError("shared_domain needs an explicit domain_id")
        return None
    try:
        return acquire(spec.domain_id, run_id=run_id)
    except DomainTaken as e:
        raise DomainInUse(str(e), spec.domain_id, taken=e) from None


def _read_json(path: str) -> dict | None:
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def _sim_failed(code: int, workdir: str, domain_id: int) -> GraphError:
    if code != FOREIGN_NODES_EXIT:
        return GraphError(f"node 'sim' exited with code {code}")
    found = (_read_json(os.path.join(workdir, "summary.json")) or {}).get("foreign_nodes", {})
    return DomainInUse(
        f"ROS domain {domain_id} already has nodes of another graph (more nodes named {found} than "
        f"this graph started): started by hand, by another user, or with shared_domain; the sim "
        f"refused to start. Stop that graph or leave out the domain id to take a free one",
        domain_id, foreign_nodes=found)


def foreign_messages(summary: dict) -> dict[str, dict[str, int]]:
    """{node: {topic: messages of other runs it dropped}} from run_graph's summary (nodes that
    dropped none left out)."""
    per_node = {"sim": summary.get("foreign", {})}
    for node in ("controller", "perception", "recorder", "live"):
        per_node[node] = (summary.get(f"{node}_stats") or {}).get("foreign", {})
    return {node: dict(c) for node, c in per_node.items() if c}


def run_graph(spec: GraphSpec, timeout_s: float | None = None, log=None, monitor=None,
              announce=None) -> dict:
    """Run the graph to the end of spec.episodes; return the sim's summary.

    The summary gains ``controller_stats`` (resets, answers, races) from the controller,
    ``perception_stats`` (published, rejected_images, infer_ms_mean) from the perception node and,
    with spec.live, ``live_stats`` from the live view (received, forwarded, throttled and
    ``missed`` per topic, clients); ``domain_id`` and ``run_id`` (what the run used),
    ``foreign_messages`` ({node: {topic: count}} of other runs' messages dropped) and their
    total ``foreign_total``. A live port in use raises GraphError before any node starts, a
    domain held by another graph DomainInUse (at once, or from the sim's start-up check).
    Raises GraphError naming the node if any process exits early or fails, or on timeout.
    ``monitor``, if given, is called every 50 ms while the graph runs with {node name: pid}
    (for example to sample memory); ``announce(domain_id, run_id)`` once the domain is held.
    """
    if spec.live:
        try:  # a port in use fails here, before any node starts
            check_port_free(spec.live_port)
        except ValueError as e:
            raise GraphError(str(e)) from None
    run_id = spec.run_id if spec.run_id is not None else new_run_id()
    lease = hold_domain(spec, run_id)
    domain_id = lease.domain_id if lease is not None else spec.domain_id
    try:
        if announce is not None:
            announce(domain_id, run_id)
        return _run_on_domain(spec, domain_id, run_id, lease, timeout_s, log, monitor)
    finally:
        if lease is not None:
            lease.release()


def _run_on_domain(spec: GraphSpec, domain_id: int, run_id: str, lease: DomainLease | None,
                   timeout_s, log, monitor) -> dict:
    sweep_orphaned_workdirs()
    os.makedirs(WORK_ROOT, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{os.getpid()}_", dir=WORK_ROOT) as workdir:
        cmds = node_commands(spec, workdir, run_id)
        env = graph_env(domain_id, spec.shared_domain)
        out = log if log is not None else subprocess.DEVNULL
        procs: dict[str, subprocess.Popen] = {}
        setup = _child_setup(spec.rt_priority if spec.mode == "realtime" else 0)
        # every node holds the domain's lock too: the id stays taken until the last one exits
        keep = (lease.fd,) if lease is not None else ()
        t0 = time.monotonic()
        interrupted = None
        try:
            for name, argv in cmds.items():
                procs[name] = subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL,
                                               stdout=out, stderr=out, start_new_session=True,
                                               preexec_fn=setup, pass_fds=keep)
            while True:
                sim_rc = procs["sim"].poll()
                if sim_rc is not None:
                    if sim_rc != 0:
                        raise _sim_failed(sim_rc, workdir, domain_id)
                    break
                for name, p in procs.items():
                    if name != "sim" and p.poll() is not None:
                        raise GraphError(f"node {name!r} exited early with code {p.returncode}")
                if timeout_s is not None and time.monotonic() - t0 > timeout_s:
                    raise GraphError(f"graph did not finish within {timeout_s} s")
                if monitor is not None:
                    monitor({name: p.pid for name, p in procs.items()})
                time.sleep(0.05)
        except KeyboardInterrupt as e:  # SIGINT, or an Interrupt from raise_on_signals
            interrupted = getattr(e, "signum", signal.SIGINT)
        finally:
            # The recorder first: it drains what the live nodes have published, then closes.
            if "recorder" in procs:
                stop({"recorder": procs["recorder"]})
            stop(procs)  # the sim writes its summary of the finished episodes on SIGTERM
        summary = _read_json(os.path.join(workdir, "summary.json"))
        if summary is not None:
            # the other nodes' counters, written as they stop
            for node, file in (("controller", "controller"), ("perception", "perception"),
                               ("recorder", "recorder"), ("live", "live")):
                stats = _read_json(os.path.join(workdir, f"{file}_stats.json"))
                if stats is not None:
                    summary[f"{node}_stats"] = stats
            summary["domain_id"], summary["run_id"] = domain_id, run_id
            summary["foreign_messages"] = foreign_messages(summary)
            summary["foreign_total"] = sum(sum(c.values()) for c in summary["foreign_messages"].values())
        if interrupted is not None:
            raise GraphInterrupted(interrupted, summary and {**summary, "interrupted": True})
        if summary is None:
            raise GraphError("the sim exited without writing its summary")
        summary["launch_wall_s"] = time.monotonic() - t0
        # start-up: from the first process's launch to the first frame (imports, model loads,
        # discovery and the nodes' handshakes); None if no frame was ever sent
        first = summary.get("first_frame_monotonic_s")
        summary["startup_s"] = first - t0 if first else None
        return summary
