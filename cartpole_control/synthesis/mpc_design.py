"""Designing a cell's MPC controller from its own perceived z (issue 35, item 1b).

Per cell (sensor, l0, plant):

1. the model: ARXHK by the `orders` pipeline of the paper protocol (issue 31: the OKID route,
   n = 4, the ARX order chosen once per observation at l0 = 1.0, ``ARX_ORDERS``) on one random
   20,000-sample dataset of the cell's own perceived z (bags/sysid, dataset 0: the trajectories
   in the order of seed 0, as Appendix E draws them);
2. the filter's measurement noise: the cell's CNN's RMSE on fresh poses
   (reports/perception/results.json), 0.1 mm on true z;
3. the weight on z, q_z, chosen once per observation at l0 = 1.0 from ``Q_GRID`` by the mean
   reward of ``episodes`` in-process episodes (seed design.EVAL_SEED, never a sweep's), then held
   for every l0 as Appendix E holds epsilon; r_u = 1, N = 20.

The record beside the controller: the data, the order, the weights and their choice, the
identified poles and zeros, the stability of the unconstrained law (LQG) with the true ZOH
linearization, and the in-process score.
"""
from __future__ import annotations

import json
import os

import numpy as np

from cartpole_sim.cells import DEFAULT_POLE_MODEL
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.simulation import Simulation
from cartpole_sim.result_store import REPO_ROOT

from cartpole_perception.estimator import FixationEstimator

from cartpole_control.evaluation.rollout import evaluate
from cartpole_control.synthesis.design import EVAL_SEED
from cartpole_control.synthesis.limits import discrete_plant
from cartpole_control.synthesis.mpc import MpcController, MpcWeights, mpc_path, save_mpc
from cartpole_control.sysid import arxhk
from cartpole_control.sysid.cell_data import SYSID_ROOT, load_cell
from cartpole_control.sysid.linear_model import LinearModel
from cartpole_control.sysid.trajectories import take_budget

ARX_ORDERS = {"true": 20, "depth": 30, "rgb": 50}  # reports/control/paper_protocol.json "orders"
SAMPLES = 20_000
Q_GRID = (1e1, 1e2, 1e3, 1e4)  # [1/m^2]
TRUE_Z_NOISE_M = 1e-4
PERCEPTION_RESULTS = os.path.join(REPO_ROOT, "reports", "perception", "results.json")


def identify(sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL, dataset: int = 0,
             samples: int = SAMPLES, root: str = SYSID_ROOT) -> tuple[LinearModel, int]:
    """(the ARXHK model of the cell's dataset, samples used)."""
    cell = load_cell(root, sensor, fixation_m, pole_model)
    data = take_budget(cell.trajs, min(samples, cell.samples), np.random.default_rng(dataset))
    return arxhk.fit(data, p=ARX_ORDERS[sensor]), int(sum(t.samples for t in data))


def measurement_noise_m(sensor: str, fixation_m: float, results: str = PERCEPTION_RESULTS) -> float:
    """The std [m] the filter assumes: the CNN's RMSE on fresh poses, or TRUE_Z_NOISE_M."""
    if sensor == "true":
        return TRUE_Z_NOISE_M
    with open(results) as f:
        for r in json.load(f):
            if r["modality"] == sensor and abs(float(r["fixation"]) - fixation_m) < 1e-9:
                return 1e-3 * float(r["rmse_mm"])
    raise ValueError(f"{results} has no {sensor} model at l0 = {fixation_m}")


def lqg_loop_stable(ctrl: MpcController, fixation_m: float, params: CartpoleParams) -> tuple[bool, float]:
    """(stable, largest |eigenvalue|) of the unconstrained law (filter and LQ gain) closed with
    the true ZOH linearization."""
    Ac, Bc, Cc, Dc = ctrl.lqg_matrices()
    P = discrete_plant(fixation_m, params)
    Ap, Bp, Cp = np.asarray(P.A), np.asarray(P.B), np.asarray(P.C)
    top = np.hstack([Ap + Bp @ Dc @ Cp, Bp @ Cc])
    bottom = np.hstack([Bc @ Cp, Ac])
    rho = float(np.max(np.abs(np.linalg.eigvals(np.vstack([top, bottom])))))
    return rho < 1.0, rho


def score(ctrl: MpcController, sensor: str, fixation_m: float, params: CartpoleParams, episodes: int,
          seed: int = EVAL_SEED) -> dict:
    """Mean reward and success of the controller in-process with the cell's perception."""
    sim = Simulation(params, fixation_m=fixation_m, seed=seed, render=() if sensor == "true" else (sensor,))
    try:
        out = evaluate(sim, ctrl, FixationEstimator(sensor, fixation_m), episodes)
    finally:
        sim.close()
    return {"mean_reward": out["mean_reward"], "success_rate": out["success_rate"], "episodes": episodes,
            "seed": seed, "fallbacks": ctrl.fallbacks, "solves": ctrl.solves,
            "mean_solve_ms": 1e3 * ctrl.solve_s_total / max(ctrl.solves, 1)}


def design(sensor: str, fixation_m: float, q_z: float, pole_model: str = DEFAULT_POLE_MODEL,
           episodes: int = 20) -> tuple[MpcController, LinearModel, MpcWeights, dict]:
    """The cell's controller for weight q_z, and its record (without the command)."""
    params = CartpoleParams(pole_model=pole_model)
    model, samples = identify(sensor, fixation_m, pole_model)
    weights = MpcWeights(q_z=float(q_z), meas_noise_m=measurement_noise_m(sensor, fixation_m))
    ctrl = MpcController(model, weights, params.force_limit_n)
    stable, rho = lqg_loop_stable(ctrl, fixation_m, params)
    result = score(ctrl, sensor, fixation_m, params, episodes)
    record = {"controller": "mpc", "sensor": sensor, "fixation": float(fixation_m), "pole_model": pole_model,
              "data_sensor": sensor, "dataset": 0, "samples": samples, "identification": "arxhk (orders pipeline)",
              "arx_order": ARX_ORDERS[sensor], "model_poles": [str(p) for p in model.poles()],
              "model_zeros": [str(z) for z in model.zeros()], "lqg_stable_with_true": stable,
              "lqg_spectral_radius": rho, "score": result}
    return ctrl, model, weights, record


def choose_q(sensor: str, pole_model: str = DEFAULT_POLE_MODEL, episodes: int = 20, grid=Q_GRID,
             fixation_m: float = 1.0, progress=None) -> tuple[float, list[dict]]:
    """(the q_z of the grid with the best mean reward at l0 = fixation_m, ties to the smaller;
    every grid point's score)."""
    rows = []
    for q in grid:
        _, _, _, rec = design(sensor, fixation_m, q, pole_model, episodes)
        rows.append({"q_z": float(q), **rec["score"]})
        if progress:
            progress()
    best = max(rows, key=lambda r: (r["mean_reward"], -r["q_z"]))
    return best["q_z"], rows


def ship(sensor: str, fixation_m: float, q_z: float, choice: list[dict], command: str,
         pole_model: str = DEFAULT_POLE_MODEL, episodes: int = 20, directory: str | None = None) -> dict:
    """Design the cell's controller with the chosen q_z and write it where the node finds it."""
    _, model, weights, record = design(sensor, fixation_m, q_z, pole_model, episodes)
    path = mpc_path(sensor, fixation_m, pole_model, **({"directory": directory} if directory else {}))
    record = {**record, "command": command, "q_choice": {"fixation": 1.0, "grid": choice}}
    save_mpc(path, model, weights, record)
    return {"path": path, **record}
