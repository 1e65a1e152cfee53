"""Recording system-identification data: the graph in lockstep under the excitation of Sec. 3.2.

Every frame is answered with u ~ U[-10, 10] N i.i.d. (cartpole_control/nodes/excitation_node.py);
episodes start from ||x(0)||_inf <= 0.05 and run until |h| > 0.6 m, |theta| > 15 deg or 500
steps. A cell (sensor, l0, pole model) is recorded as parts of ``part_episodes`` episodes,
OUT/<cell name>/part_<k>/ (rosbag2 MCAP with z, u and the full state), each with its own seed
(seed * 100003 + k), so an interrupted collection loses at most the part in flight and a rerun
resumes. Used by scripts/collect_sysid.py.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass

from cartpole_sim.bags.reader import BagReader
from cartpole_sim.cells import cell_name
from cartpole_sim.runtime.graph import GraphSpec, run_graph

EXCITATION_N = 10.0  # the excitation's bound [N] (excitation.py)


def cell_dir(out: str, sensor: str, fixation: float, pole_model: str = "point_mass") -> str:
    """OUT/<sensor>_l0_<l0>[_rod]: where a cell's parts are recorded."""
    return os.path.join(out, cell_name(sensor, fixation, pole_model))


def part_complete(path: str, episodes: int) -> bool:
    """Whether the bag at `path` is closed (not truncated) and holds `episodes` episodes."""
    if not os.path.exists(os.path.join(path, "metadata.yaml")):
        return False
    reader = BagReader(path)
    return not reader.truncated and len(reader.episode_events()) >= episodes


@dataclass(frozen=True)
class Collection:
    """What a collection records for every cell: `episodes` episodes in parts of
    `part_episodes` under OUT (`out`), seeded from `seed`, on `domain_id` (None: a free one),
    of the plant `pole_model`; `command` is written beside the bags."""

    out: str
    episodes: int
    part_episodes: int = 250
    seed: int = 0
    domain_id: int | None = None
    pole_model: str = "point_mass"
    command: str = ""


def collect_cell(plan: Collection, sensor: str, fixation: float, bar) -> dict:
    """Record the cell's missing parts (``bar``: a tqdm bar advanced by episodes, finished
    parts included); returns {fixation, sensor, pole_model, episodes, dir, new_steps,
    steps_per_s}. Raises GraphError if a graph fails."""
    out, episodes, part_episodes, seed = plan.out, plan.episodes, plan.part_episodes, plan.seed
    domain_id, pole_model, command = plan.domain_id, plan.pole_model, plan.command
    cdir = cell_dir(out, sensor, fixation, pole_model)
    os.makedirs(cdir, exist_ok=True)
    parts = (episodes + part_episodes - 1) // part_episodes
    steps, wall = 0, 0.0
    for k in range(parts):
        n = min(part_episodes, episodes - k * part_episodes)
        path = os.path.join(cdir, f"part_{k:03d}")
        if part_complete(path, n):
            bar.update(n)
            continue
        shutil.rmtree(path, ignore_errors=True)  # a part cut short is recorded again whole
        spec = GraphSpec(controller="excitation", sensor=sensor, fixation=fixation, episodes=n,
                         pole_model=pole_model, seed=seed * 100003 + k, domain_id=domain_id, bag=path)
        t0 = time.monotonic()
        result = run_graph(spec, timeout_s=60 + 2.0 * n * (5 if sensor != "true" else 1))
        wall += time.monotonic() - t0
        steps += result["steps"]
        bar.update(n)
    with open(os.path.join(cdir, "collection.json"), "w") as f:
        json.dump({"sensor": sensor, "fixation": fixation, "pole_model": pole_model, "episodes": episodes, "parts": parts,
                   "part_episodes": part_episodes, "seed": seed, "excitation_n": EXCITATION_N,
                   "command": command}, f, indent=1)
    return {"fixation": fixation, "sensor": sensor, "pole_model": pole_model, "episodes": episodes, "dir": cdir,
            "new_steps": steps, "steps_per_s": steps / wall if wall else None}
