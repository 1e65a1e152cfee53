"""The conjecture study's samples axis (issue 35, item 3): the model-based families identified
again from fewer of the cell's own samples, measured as studies/conjecture.py measures the
shipped controllers.

For each budget, the cell's model is identified by mpc_design.identify (the `orders` ARXHK
pipeline, dataset 0: the budget's trajectories in the order of seed 0, as Appendix E draws
them) and closed by the MPC controller or the gain-scheduled LQ controller with the cell's
shipped MPC weights and filter noise, held for every budget as Appendix E holds epsilon. Each
row holds the region of attraction on the same grid and the in-process reward of the same
episodes (seed design.EVAL_SEED) as the shipped rows, in the same store, keyed by this code,
the bags' content, the MPC file and the CNN.
"""
from __future__ import annotations

import json

from cartpole_sim.result_store import ResultStore, cache_key, combine, file_digest, source_digest

from cartpole_perception.estimator import model_path

from cartpole_control.evaluation.region_of_attraction import ANGLES_DEG, POSITIONS_M
from cartpole_control.studies.conjecture import CODE, STORE, cached_row, measure_controller
from cartpole_control.synthesis import mpc_design
from cartpole_control.synthesis.mpc import MpcController, load_mpc, mpc_path
from cartpole_control.synthesis.scheduled_lq import ScheduledLqController
from cartpole_control.sysid.cell_data import SYSID_ROOT, load_cell

FAMILIES = ("mpc", "scheduled")
BUDGETS = (2_000, 5_000, 10_000, 15_000, 20_000)  # identification samples
BUDGET_CODE = CODE + ("cartpole_control/studies/conjecture_budgets.py", "cartpole_control/synthesis/mpc_design.py",
                      "cartpole_control/synthesis/scheduled_lq.py", "cartpole_control/sysid")


def budget_controller(family: str, sensor: str, fixation_m: float, samples: int, pole_model: str = "point_mass",
                      root: str = SYSID_ROOT):
    """(the family's controller identified from `samples` of the cell's own samples with the
    cell's shipped MPC weights, the samples used)."""
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")
    model, used = mpc_design.identify(sensor, fixation_m, pole_model, samples=samples, root=root)
    weights = load_mpc(mpc_path(sensor, fixation_m, pole_model), pole_model)[1]
    return (MpcController if family == "mpc" else ScheduledLqController)(model, weights), used


def budget_rows(sensor: str, fixation_m: float, budgets=BUDGETS, families=FAMILIES, pole_model: str = "point_mass",
                episodes: int = 20, store: str = STORE, positions_m=POSITIONS_M, angles_deg=ANGLES_DEG,
                root: str = SYSID_ROOT, progress=None) -> list[dict]:
    """One row per (budget, family) of the cell, from the store where it holds the row's key."""
    cache = ResultStore(store)
    cell = load_cell(root, sensor, fixation_m, pole_model)
    digests = [cell.digest, file_digest(mpc_path(sensor, fixation_m, pole_model))]
    if sensor != "true":
        digests.append(file_digest(model_path(sensor, fixation_m)))
    out = []
    for samples in budgets:
        for fam in families:
            what = json.dumps(["budget", fam, sensor, round(float(fixation_m), 6), pole_model, int(samples), episodes,
                               [float(h) for h in positions_m], [float(a) for a in angles_deg]])
            key = cache_key(what, source_digest(BUDGET_CODE), combine(*digests))
            out.append(cached_row(cache, key, lambda: budget_row(fam, sensor, fixation_m, samples, pole_model, episodes,
                                                                 positions_m, angles_deg, root, progress),
                                  len(positions_m) * len(angles_deg), progress))
    return out


def budget_row(family: str, sensor: str, fixation_m: float, samples: int, pole_model: str, episodes: int,
               positions_m, angles_deg, root: str, progress=None) -> dict:
    """One row of the samples axis: the family identified from `samples`, measured."""
    ctrl, used = budget_controller(family, sensor, fixation_m, samples, pole_model, root)
    return {"sensor": sensor, "l0": float(fixation_m), "plant": pole_model, "controller": family,
            "budget": int(samples), "samples": used, "data": f"identification, {sensor} z (orders pipeline), dataset 0",
            **measure_controller(ctrl, sensor, fixation_m, pole_model, episodes, positions_m, angles_deg, progress)}
