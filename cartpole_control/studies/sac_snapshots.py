"""SAC's side of the conjecture study's samples axis (issue 35, item 3): the policy snapshots of
one training run, each measured as studies/conjecture.py measures the shipped controllers.

A run of the cell's shipped recipe with ``scripts/train_sac.py --snapshot-every N`` ships its
policy every N env steps in <policy>_snapshots/ with an index.json (the cell, the command, the
seed, and per snapshot its env_steps and file; sac/training.py). Each snapshot gives one row:
the region of attraction on the same grid and the in-process reward of the same episodes
(seed design.EVAL_SEED) as the shipped rows, its samples the env steps it had trained for. The
rows sit beside the model-based families' (studies/conjecture_budgets.py) in the same store,
keyed by this code, the snapshot's file and the CNN.
"""
from __future__ import annotations

import json
import os

from cartpole_sim.result_store import ResultStore, cache_key, combine, file_digest, source_digest

from cartpole_perception.estimator import model_path

from cartpole_control.evaluation.region_of_attraction import ANGLES_DEG, POSITIONS_M
from cartpole_control.sac.policy import SacController
from cartpole_control.studies.conjecture import CODE, STORE, cached_row, measure_controller

SNAPSHOT_CODE = CODE + ("cartpole_control/studies/sac_snapshots.py",)


def read_snapshots(directory: str) -> dict:
    """The index.json of a <policy>_snapshots/ directory (train_sac.py --snapshot-every), with
    each snapshot's absolute path; ValueError naming what is missing."""
    path = os.path.join(directory, "index.json")
    if not os.path.exists(path):
        raise ValueError(f"{directory}: no index.json (made by scripts/train_sac.py --snapshot-every N)")
    with open(path) as f:
        index = json.load(f)
    if not index.get("snapshots"):
        raise ValueError(f"{path}: no snapshots")
    return {**index, "snapshots": [{**s, "path": os.path.join(directory, s["file"])} for s in index["snapshots"]]}


def sac_snapshot_rows(directory: str, episodes: int = 20, store: str = STORE, positions_m=POSITIONS_M,
                      angles_deg=ANGLES_DEG, progress=None) -> list[dict]:
    """One row per policy snapshot of the run in `directory`, measured on the run's cell, from
    the store where it holds the row's key (this code, the snapshot's file and the CNN)."""
    index = read_snapshots(directory)
    sensor, fixation_m, pole_model = index["sensor"], float(index["fixation"]), index["pole_model"]
    cache = ResultStore(store)
    cnn = [file_digest(model_path(sensor, fixation_m))] if sensor != "true" else []
    out = []
    for shot in index["snapshots"]:
        what = json.dumps(["sac_snapshot", sensor, round(fixation_m, 6), pole_model, int(shot["env_steps"]), episodes,
                           [float(h) for h in positions_m], [float(a) for a in angles_deg]])
        key = cache_key(what, source_digest(SNAPSHOT_CODE), combine(file_digest(shot["path"]), *cnn))

        def make(shot=shot):
            ctrl = SacController.load(shot["path"])
            return {"sensor": sensor, "l0": fixation_m, "plant": pole_model, "controller": "sac",
                    "budget": int(shot["env_steps"]), "samples": int(shot["env_steps"]),
                    "data": f"SAC env steps (a snapshot of `{index.get('command', '?')}`)",
                    **measure_controller(ctrl, sensor, fixation_m, pole_model, episodes, positions_m, angles_deg,
                                         progress)}
        out.append(cached_row(cache, key, make, len(positions_m) * len(angles_deg), progress))
    return out
