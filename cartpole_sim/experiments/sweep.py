"""Evaluation sweeps: a grid of cells, each run through the ROS graph, recorded, scored from its bag.

A cell is (fixation l0, sensor, controller, seed, pole model). ``run_cell`` starts the cell's graph in
lockstep on a ROS_DOMAIN_ID no other graph on the host holds (graph.py, domains.py: parallel
cells, two sweeps at once and a graph in another terminal never hear each other), records it to ``<bag root>/<cell>/`` and scores it from that bag's episode events:
mean reward (steps survived), success rate (reached 500 steps), reward percentiles 25/50/75,
steps/s. A ``result_store.ResultStore`` (``sweep_store``) appends each finished cell to ``STORE/cells.jsonl`` at once, so an
interrupted sweep loses no finished cell and a rerun resumes with the cells that are missing.
Each record carries its ``provenance`` (``provenance``: a hash of the package's code and of
every shipped file the cell's graph loads); a rerun skips a cell only if a record of the same
provenance is stored, so a changed controller, model or code runs the cell again.
Backends: ``local`` (a process pool) and ``ray`` (one Ray task per cell, ray_backend.py: the
nodes share nothing with the driver but the network; bags travel back, provenance is checked on
the node); both call ``run_cell``, so each node takes its cells' domains from its own host's
locks. A cell asks for ``cell_resources`` (the ray backend's scheduling, and the summary).

A cell whose nodes dropped any message of another run (run_graph's
``foreign_total``; none is ever applied, but its timing was shared) is invalid: run_cell runs it
again on a fresh domain, up to MAX_ATTEMPTS times, and keeps the invalid attempts in the record
(``invalid_attempts``); a record still invalid after them (``valid``: false) is stored, shown, and
run again by the next sweep.

Why one module of about 320 lines: cells, their provenance, the two backends and the store are
one mechanism (what a cell is decides when it reruns and where it runs); the report is
sweep_report.py.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from itertools import product

from cartpole_sim.bags.reader import BagReader
from cartpole_sim.cells import DEFAULT_POLE_MODEL, SAC_RECIPES, cell_name
from cartpole_sim.result_store import REPO_ROOT, ResultStore, file_digest, source_digest
from cartpole_sim.plant.episode import score
from cartpole_sim.runtime.domains import POOL
from cartpole_sim.runtime.graph import GraphSpec, run_graph

BACKENDS = ("local", "ray")
MAX_ATTEMPTS = 3  # runs of a cell whose nodes heard another run's messages, before it stays invalid


@dataclass(frozen=True)
class Cell:
    fixation: float
    sensor: str
    controller: str
    seed: int
    episodes: int
    pole_model: str = DEFAULT_POLE_MODEL
    # A controller file to run instead of the shipped one (the controller node's
    # controller_path), and the label that names it in the key; "" for the shipped controller.
    controller_file: str = ""
    label: str = ""
    # The SAC recipe whose policy a sac cell runs (cells.SAC_RECIPES): the shipped one or the
    # paper's; named in the key when not the shipped one.
    sac_recipe: str = "shipped"

    def __post_init__(self) -> None:
        if bool(self.controller_file) != bool(self.label):
            raise ValueError("a cell's controller_file and label come together (both or neither)")
        if self.sac_recipe not in SAC_RECIPES:
            raise ValueError(f"sac_recipe must be one of {tuple(SAC_RECIPES)}, got {self.sac_recipe!r}")
        if self.sac_recipe != "shipped" and (self.controller != "sac" or self.controller_file):
            raise ValueError("a SAC recipe other than the shipped one is for sac cells without a controller_file")

    @property
    def variant(self) -> str:
        """What the key names besides the cell: the label, or a non-shipped SAC recipe ('' if neither)."""
        return self.label or ("" if self.sac_recipe == "shipped" else self.sac_recipe)

    @property
    def key(self) -> str:
        """<controller>[_<variant>]_<cell name>_seed<seed> (cells.cell_name: a rod cell ends in _rod)."""
        variant = f"_{self.variant}" if self.variant else ""
        return f"{self.controller}{variant}_{cell_name(self.sensor, self.fixation, self.pole_model)}_seed{self.seed}"


def grid(fixations, sensors, controllers, seeds, episodes: int,
         pole_models=(DEFAULT_POLE_MODEL,), sac_recipe: str = "shipped") -> list[Cell]:
    """The cells of the sweep, in a fixed order (pole model, fixation, sensor, controller, seed);
    the sac cells run `sac_recipe`'s policies."""
    return [Cell(float(f), s, c, int(seed), int(episodes), pm, sac_recipe=sac_recipe if c == "sac" else "shipped")
            for pm, f, s, c, seed in product(pole_models, fixations, sensors, controllers, seeds)]


PACKAGES = ("cartpole_sim", "cartpole_perception", "cartpole_control")


def package_dirs(root: str = REPO_ROOT) -> list[str]:
    """Every directory of the packages that holds .py files, relative to `root` (source_digest
    does not descend, so each subpackage is named)."""
    out = []
    for pkg in PACKAGES:
        for base, dirs, files in os.walk(os.path.join(root, pkg)):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            if any(f.endswith(".py") for f in files):
                out.append(os.path.relpath(base, root))
    return sorted(out)


def code_version() -> str:
    """The digest of the packages' code (result_store.source_digest: docstrings and comments do
    not count), every subpackage included: what ran a cell."""
    return source_digest(package_dirs())


# CPUs a cell's graph keeps busy (its sim, perception, controller and recorder processes take
# turns in lockstep; an image cell adds the renderer and the CNN's thread), what the ray backend
# asks Ray for. The CNN runs on CPU (perception_node torch_threads 1): no GPU is asked for.
CELL_CPUS = {"true": 1.0, "image": 2.0}


def cell_resources(cell: Cell) -> dict[str, float]:
    """The Ray resources of one cell: {"num_cpus": ..., "num_gpus": 0}."""
    return {"num_cpus": CELL_CPUS["true" if cell.sensor == "true" else "image"], "num_gpus": 0.0}


def cell_inputs(cell: Cell) -> dict[str, str]:
    """{file name: content hash} of the shipped files the cell's graph loads (its H-infinity
    controller or SAC policy, and its CNN); a missing file hashes as "missing"."""
    from cartpole_control.synthesis.hinf import controller_path
    from cartpole_control.synthesis.mpc import mpc_path
    from cartpole_control.sac.policy import policy_path
    from cartpole_perception.estimator import model_path

    paths = []
    if cell.controller_file:
        paths.append(cell.controller_file)
    elif cell.controller == "hinf":
        paths.append(controller_path(cell.sensor, cell.fixation, pole_model=cell.pole_model))
    elif cell.controller == "sac":
        paths.append(policy_path(cell.sensor, cell.fixation, cell.pole_model, cell.sac_recipe))
    elif cell.controller in ("mpc", "scheduled"):  # the scheduled LQ runs on the MPC file's model
        paths.append(mpc_path(cell.sensor, cell.fixation, cell.pole_model))
    if cell.sensor != "true":
        paths.append(model_path(cell.sensor, cell.fixation))
    return {os.path.basename(p): file_digest(p) if os.path.exists(p) else "missing" for p in paths}


def provenance(cell: Cell, code: str | None = None) -> dict:
    """What a cell's result depends on besides the cell itself: the code and the shipped files."""
    return {"code": code or code_version(), "inputs": cell_inputs(cell)}


def controller_params(cell: Cell) -> dict:
    """The controller node's parameters a cell sets: its controller file (hinf_node's
    controller_path, sac_node's policy_path) or its SAC recipe; none for a shipped controller."""
    if cell.controller_file:
        name = "policy_path" if cell.controller == "sac" else "controller_path"
        return {name: os.path.abspath(cell.controller_file)}
    return {"recipe": cell.sac_recipe} if cell.sac_recipe != "shipped" else {}


def rewards_from_bag(bag_dir: str) -> list[int]:
    """Steps survived per finished episode, from the bag's /cartpole/episode end events."""
    events = BagReader(bag_dir).episode_events()
    return [ev["steps"] for _, ev in sorted(events.items()) if ev.get("steps") is not None]


def until_valid(run, attempts: int = MAX_ATTEMPTS) -> tuple[dict, list[dict]]:
    """Call run() (a graph run's summary) until its nodes dropped no message of another run
    (``foreign_total`` 0), at most `attempts` times; returns (the last summary, what the
    invalid runs before it were: domain, run id, counts by node and topic, mean reward)."""
    invalid = []
    for _ in range(attempts):
        summary = run()
        if not summary.get("foreign_total"):
            break
        if len(invalid) < attempts - 1:
            invalid.append({k: summary.get(k) for k in ("domain_id", "run_id", "foreign_total",
                                                        "foreign_messages", "mean_reward")})
    return summary, invalid


def run_cell(cell: Cell, bag_root: str, domain_id: int | None = None, bag_images: bool = False,
             timeout_s: float | None = None, progress_path: str | None = None,
             cell_provenance: dict | None = None, log=None) -> dict:
    """Run one cell through the graph, record it, and score it from its bag.

    The graph runs on `domain_id`, or (None) on a free one. The bag goes to BAG_ROOT/<cell.key>/
    (an unfinished one from an interrupted run is replaced). Camera images are recorded only
    with bag_images (a 100-episode image cell is several hundred MB; the images are
    reproducible from the recorded states and seed). A run whose nodes heard another run's
    messages is run again (until_valid). Raises RuntimeError if the bag's episodes disagree
    with the sim's own count. `log`: a file the nodes' output goes to (run_graph; None: nowhere).
    """
    bag = os.path.join(bag_root, cell.key)
    spec = GraphSpec(controller=cell.controller, sensor=cell.sensor, fixation=cell.fixation,
                     pole_model=cell.pole_model, episodes=cell.episodes, seed=cell.seed, domain_id=domain_id, bag=bag,
                     bag_images=bag_images,
                     sim_params={"progress_path": progress_path} if progress_path else {},
                     controller_params=controller_params(cell))

    def run() -> dict:
        if os.path.exists(bag):
            shutil.rmtree(bag)
        os.makedirs(os.path.dirname(bag), exist_ok=True)
        return run_graph(spec, timeout_s=timeout_s, log=log)

    t0 = time.monotonic()
    summary, invalid = until_valid(run)
    rewards = rewards_from_bag(bag)
    sim_rewards = [r["steps"] for r in summary.get("results", [])]
    if rewards != sim_rewards:
        raise RuntimeError(f"{cell.key}: the bag's episodes {rewards[:5]}... disagree with the sim's "
                           f"{sim_rewards[:5]}... ({len(rewards)} vs {len(sim_rewards)})")
    return {**asdict(cell), "key": cell.key, **score(rewards), "rewards": rewards,
            "steps": summary["steps"], "steps_per_s": summary["steps_per_s"], "startup_s": summary.get("startup_s"),
            "wall_s": time.monotonic() - t0, "domain_id": summary["domain_id"], "run_id": summary["run_id"],
            "valid": not summary["foreign_total"], "foreign_messages": summary["foreign_messages"],
            "invalid_attempts": invalid,
            "lockstep_timeouts": summary.get("lockstep_timeouts", 0),
            "stale_forces": summary.get("stale_forces", 0),
            "future_forces": summary.get("future_forces", 0),
            "bag": bag, "provenance": cell_provenance or provenance(cell)}


def sweep_store(directory: str) -> ResultStore:
    """DIR/cells.jsonl: one record per finished cell, written and flushed as it finishes."""
    return ResultStore(os.path.join(directory, "cells.jsonl"))


def _progress_file(cell: Cell) -> str:
    return os.path.join(tempfile.gettempdir(), f"cartpole_sweep_{os.getpid()}_{cell.key}.json")


def read_progress(path: str) -> int:
    """Steps the cell's sim has finished so far (0 before its first episode ends)."""
    try:
        with open(path) as f:
            return int(json.load(f)["steps"])
    except (OSError, ValueError, KeyError):
        return 0


def cells_to_run(cells: list[Cell], done: dict[str, dict], current: dict[str, dict]) -> list[tuple[int, Cell]]:
    """(grid index, cell) of the cells with no valid stored record of their current provenance."""
    return [(i, c) for i, c in enumerate(cells)
            if c.key not in done or done[c.key].get("provenance") != current[c.key]
            or not done[c.key].get("valid", True)]


@dataclass(frozen=True)
class SweepOptions:
    """How a sweep runs its cells: on `backend` ("local": `workers` graphs at once on this host,
    default one per CPU; "ray": on the Ray cluster at `address`, None: a local one), recording
    images into the bags or not (`bag_images`), each cell given up after `timeout_s` s of wall
    time (None: never)."""

    backend: str = "local"
    workers: int | None = None
    address: str | None = None
    bag_images: bool = False
    timeout_s: float | None = None


class SweepFailed(RuntimeError):
    """Cells of a sweep failed after their retries (ray backend); the others are stored."""


def failed_store(directory: str) -> ResultStore:
    """DIR/failed.jsonl: the newest failure of each cell that failed after its retries (ray)."""
    return ResultStore(os.path.join(directory, "failed.jsonl"))


def run_sweep(cells: list[Cell], out_dir: str, options: SweepOptions = SweepOptions(),
              on_result=None, on_progress=None, bag_root: str | None = None) -> list[dict]:
    """Run the cells without a record of their current provenance in OUT/cells.jsonl, as
    `options` say; return every cell's record (the newest stored), in grid order.

    Bags go to bag_root/<cell>/ (default OUT/bags), on the ray backend too (they travel back).

    on_result(record) is called as each cell finishes (after it is stored); on_progress(steps)
    with the steps of the running cells, about once a second. Local backend: a failing cell
    raises after the finished ones are stored. Ray backend: a cell that still fails after its
    retries is written to OUT/failed.jsonl with its error, the other cells go on, and
    SweepFailed is raised at the end.
    """
    backend, workers, address = options.backend, options.workers, options.address
    bag_images, timeout_s = options.bag_images, options.timeout_s
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    store = sweep_store(out_dir)
    done = store.load()
    code = code_version()
    current = {c.key: provenance(c, code) for c in cells}
    todo = cells_to_run(cells, done, current)
    workers = max(1, workers or os.cpu_count() or 1)
    if workers > len(POOL):
        raise ValueError(f"{workers} parallel cells need more ROS_DOMAIN_IDs than the {len(POOL)} "
                         f"of {POOL.start}..{POOL.stop - 1}; use at most {len(POOL)} workers")
    bag_root = os.path.abspath(bag_root or os.path.join(out_dir, "bags"))
    for _, c in todo:
        done.pop(c.key, None)  # a record of other code or inputs is replaced, not returned

    def finished(rec):
        store.put(rec)
        done[rec["key"]] = rec
        if on_result:
            on_result(rec)

    failures = []

    def failed(cell, error):
        failures.append(cell.key)
        failed_store(out_dir).put({"key": cell.key, "cell": asdict(cell), "error": error,
                                   "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")})

    def running(steps):
        if on_progress:
            # finished cells are counted by the caller's on_result: only the running ones here
            on_progress(steps)

    if todo and backend == "local":
        # domain None: each cell's graph takes a free id when it starts (domains.py)
        args = [(c, bag_root, None, bag_images, timeout_s, _progress_file(c), current[c.key]) for _, c in todo]
        try:
            _run_local(args, workers, finished,
                       lambda: running(sum(read_progress(a[5]) for a in args if a[0].key not in done)))
        finally:
            for a in args:
                if os.path.exists(a[5]):
                    os.remove(a[5])
    elif todo:
        from cartpole_sim.experiments.ray_backend import run_ray

        run_ray([(c, current[c.key]) for _, c in todo], bag_root, address, bag_images, timeout_s,
                finished, failed, running)
    if failures:
        raise SweepFailed(f"{len(failures)} cell(s) failed after their retries: {', '.join(failures)}; "
                          f"errors in {failed_store(out_dir).path}")
    return [done[c.key] for c in cells if c.key in done]


def _run_local(args, workers, finished, progress) -> None:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending = {pool.submit(run_cell, *a) for a in args}
        try:
            while pending:
                ready, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
                for fut in ready:
                    finished(fut.result())
                progress()
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise
