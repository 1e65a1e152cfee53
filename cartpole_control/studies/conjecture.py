"""The paper's open conjecture, measured (issue 35): region of attraction and data spent, per
controller family, on the same axes.

Sec. 5 of the paper conjectures that a richer model and a more sophisticated robust controller
could match the RL controllers' regions of attraction with much less data. For every cell
(sensor, l0, plant) and controller family (``shipped_controllers.FAMILIES``: the shipped
H-infinity controller, the MPC controller, the gain-scheduled LQ controller on the MPC's model,
the SAC policy), this module measures in-process,
with the cell's real renderer and CNN:

- the region of attraction (evaluation/region_of_attraction.py: steps survived from rest on
  the (h0, theta0) grid; its theta slice at h0 = 0 and its area);
- the mean reward and success rate of ``episodes`` episodes from the paper's random initial
  states (seed design.EVAL_SEED, never a sweep's);
- the environment samples the controller was made from, read from its record: the
  identification samples of a model-based controller (and which observation they were of: a
  shipped H-infinity controller may be identified from true z or the full state, which the
  row says), the env steps of a SAC policy's training (of the true-z policy it was transferred
  from, for the depth policies).

One ablation beside the families, ``mpc_true_model``: the cell's MPC weights and filter on the
model the true-z cell identified (same l0), run on the cell's perception. It is not a
controller of the cell's own data (a departure the row names); it says how much of an image
cell's gap is the model identified from the CNN's coloured error rather than the control law.

Rows are kept in a result store keyed by the code of this study and the evaluation modules and
by the controller's file and the CNN's weights, so a rerun only measures what changed.
"""
from __future__ import annotations

import json
import os

from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.simulation import Simulation
from cartpole_sim.result_store import REPO_ROOT, ResultStore, cache_key, combine, file_digest, source_digest

from cartpole_perception.estimator import FixationEstimator, model_path

from cartpole_control.evaluation.region_of_attraction import ANGLES_DEG, POSITIONS_M, region_of_attraction
from cartpole_control.evaluation.rollout import evaluate
from cartpole_control.studies.shipped_controllers import FAMILIES, shipped_controller, shipped_file
from cartpole_control.synthesis.design import EVAL_SEED
from cartpole_control.synthesis.mpc import MpcController, load_mpc, mpc_path

ABLATIONS = ("mpc_true_model",)

STORE = os.path.join(REPO_ROOT, "runs", "conjecture", "rows.jsonl")
CODE = ("cartpole_control/studies/conjecture.py", "cartpole_control/evaluation", "cartpole_control/sac/policy.py",
        "cartpole_control/synthesis/hinf.py", "cartpole_control/synthesis/mpc.py", "cartpole_sim/plant",
        "cartpole_perception/estimator.py", "cartpole_perception/cnn.py")


def samples_spent(controller: str, record: dict) -> dict:
    """{"samples", "data"}: the environment samples a controller was made from and what they
    were (a model-based controller's identification data, a SAC policy's env steps)."""
    if controller == "mpc_true_model":
        return {"samples": int(record["samples"]), "data": "identification, true z (ablation: not the cell's own z)"}
    if controller == "sac":
        transferred = "--transfer-from" in record.get("command", "")
        return {"samples": int(record["env_steps"]),
                "data": "SAC env steps" + (" (of the true-z policy, transferred)" if transferred else "")}
    source = record.get("data_sensor", record.get("sensor"))
    method = record.get("method", record.get("identification", ""))
    what = "full state" if method == "fullstate" else f"{source} z"
    return {"samples": int(record["samples"]), "data": f"identification, {what} ({method})"}


def controller_record(controller: str, path: str) -> dict:
    """The record written beside (or inside) a shipped controller."""
    meta = os.path.splitext(path)[0] + ".json" if controller == "sac" else path
    with open(meta) as f:
        return json.load(f)


def files(controller: str, sensor: str, fixation_m: float, pole_model: str = "point_mass") -> list[str]:
    """The files a row's controller is made of: the shipped file of the family, or for the
    ablation the true-z cell's MPC controller (its model) and the cell's own (its weights)."""
    if controller == "mpc_true_model":
        return [mpc_path("true", fixation_m, pole_model), mpc_path(sensor, fixation_m, pole_model)]
    return [shipped_file(controller, sensor, fixation_m, pole_model)]


def mpc_on_true_model(sensor: str, fixation_m: float, pole_model: str = "point_mass") -> MpcController:
    """The cell's MPC weights and filter on the true-z cell's identified model."""
    model_file, weights_file = files("mpc_true_model", sensor, fixation_m, pole_model)
    return MpcController(load_mpc(model_file, pole_model)[0], load_mpc(weights_file, pole_model)[1])


def measure(controller: str, sensor: str, fixation_m: float, pole_model: str = "point_mass", episodes: int = 20,
            positions_m=POSITIONS_M, angles_deg=ANGLES_DEG, progress=None) -> dict:
    """One row: the family's shipped controller of the cell (or the ablation), its region of
    attraction, its in-process reward and the samples it was made from."""
    path = files(controller, sensor, fixation_m, pole_model)[0]
    if controller == "mpc_true_model":
        ctrl = mpc_on_true_model(sensor, fixation_m, pole_model)
    else:
        ctrl = shipped_controller(controller, sensor, fixation_m, pole_model)
    return {"sensor": sensor, "l0": float(fixation_m), "plant": pole_model, "controller": controller,
            "file": os.path.relpath(path, REPO_ROOT),
            **samples_spent(controller, controller_record(controller, path)),
            **measure_controller(ctrl, sensor, fixation_m, pole_model, episodes, positions_m, angles_deg, progress)}


def measure_controller(ctrl, sensor: str, fixation_m: float, pole_model: str = "point_mass", episodes: int = 20,
                       positions_m=POSITIONS_M, angles_deg=ANGLES_DEG, progress=None) -> dict:
    """A reset()/act() controller's region of attraction and in-process reward on the cell."""
    est = FixationEstimator(sensor, fixation_m)
    sim = Simulation(CartpoleParams(pole_model=pole_model), fixation_m=fixation_m, seed=EVAL_SEED,
                     render=() if sensor == "true" else (sensor,))
    try:
        roa = region_of_attraction(sim, ctrl, est, positions_m, angles_deg, progress)
        score = evaluate(sim, ctrl, est, episodes)
    finally:
        sim.close()
    return {"mean_reward": score["mean_reward"], "success_rate": score["success_rate"], "stderr": score["stderr"],
            "episodes": episodes, "seed": EVAL_SEED, "roa_max_angle_deg": roa["max_angle_deg"],
            "roa_area": roa["area"], "roa_area_m_deg": roa["area_m_deg"], "roa": roa}


def row_key(controller: str, sensor: str, fixation_m: float, pole_model: str, episodes: int,
            positions_m, angles_deg) -> str:
    """The store's key: this study's code, the controller's file and the cell's CNN weights."""
    digests = [file_digest(f) for f in files(controller, sensor, fixation_m, pole_model)]
    if sensor != "true":
        digests.append(file_digest(model_path(sensor, fixation_m)))
    what = json.dumps([controller, sensor, round(float(fixation_m), 6), pole_model, episodes,
                       [float(h) for h in positions_m], [float(a) for a in angles_deg]])
    return cache_key(what, source_digest(CODE), combine(*digests))


def applicable(cells, families=FAMILIES, pole_model: str = "point_mass") -> list[tuple[str, float, str]]:
    """(sensor, l0, family) of `cells` x `families` that have their files (the ablation is left
    out on true z, where it is the family itself)."""
    return [(sensor, l0, fam) for sensor, l0 in cells for fam in families
            if not (fam in ABLATIONS and sensor == "true")
            and all(os.path.exists(f) for f in files(fam, sensor, l0, pole_model))]


def rows(cells, families=FAMILIES, pole_model: str = "point_mass", episodes: int = 20, store: str = STORE,
         positions_m=POSITIONS_M, angles_deg=ANGLES_DEG, progress=None) -> list[dict]:
    """measure() for every (sensor, l0) of `cells` and family, from the store where it holds the
    row's key; families without a shipped file for a cell are left out."""
    cache = ResultStore(store)
    trials = len(positions_m) * len(angles_deg)
    return [cached_row(cache, row_key(fam, sensor, l0, pole_model, episodes, positions_m, angles_deg),
                       lambda: measure(fam, sensor, l0, pole_model, episodes, positions_m, angles_deg, progress),
                       trials, progress)
            for sensor, l0, fam in applicable(cells, families, pole_model)]


def cached_row(cache: ResultStore, key: str, make, trials: int, progress=None) -> dict:
    """The store's row of `key` (the progress hook called once per grid trial it stands for),
    or make() measured and put there; without the key."""
    row = cache.get(key)
    if row is None:
        row = cache.put({"key": key, **make()})
    elif progress:
        for _ in range(trials):
            progress()
    return {k: v for k, v in row.items() if k != "key"}
