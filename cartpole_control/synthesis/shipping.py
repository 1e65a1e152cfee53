"""Shipping H-infinity controllers from recorded bags (Appendix C and D; scripts/synthesize.py).

Per cell (sensor, l0, plant) and identification method: identify `datasets` models on random
budgets of `samples` samples of the cell's bags (cell_data), synthesize and check each
(design.design), score it in the sim with the cell's perception (mean reward over validation
episodes, seed design.EVAL_SEED), and ship the dataset of median score to
controllers/hinf_<method>_<cell>.json (cells.hinf_file) with its model, gamma, ||T||_inf (true
plant), the Theorem 1 bound, its maximum stabilized initial angle [deg], every dataset's score
and the command. ``synthesize_cells`` runs that over a plan of cells, choosing the weights
(weight_selection) first where asked.
"""
from __future__ import annotations

import json
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from cartpole_sim.cells import DEFAULT_POLE_MODEL, PLANT_SUFFIX
from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.sysid.cell_data import SYSID_ROOT, cell_dir, load_cell, require_cells
from cartpole_control.synthesis.design import identify, max_angle, score
from cartpole_control.synthesis.hinf import CONTROLLER_DIR, controller_path, save_controller
from cartpole_control.synthesis.hinf_synthesis import PAPER_EPSILON
from cartpole_sim.result_store import REPO_ROOT
from cartpole_control.synthesis.weight_selection import EPSILON_GRID, NOISE_WEIGHT_GRID, choose_weights, design_or_none, weights_key


def pick_median(runs: Sequence[tuple]) -> tuple | None:
    """The run (score, dataset, design, record, model) of median score (upper median if even);
    if that one gave no controller, the best that did; None if none did."""
    ranked = sorted(runs, key=lambda r: r[0])
    pick = ranked[len(ranked) // 2]
    if pick[2] is None:
        pick = next((r for r in reversed(ranked) if r[2] is not None), None)
    return pick


@dataclass
class SynthesisPlan:
    """What scripts/synthesize.py was asked for. epsilon / noise_weight: 'auto' (cross-validated
    at l0 = 1.0, kept in out/epsilon.json), 'paper' (epsilon only) or a number as text."""

    fixations: Sequence[float] = (1.0,)
    sensors: Sequence[str] = ("true",)
    methods: Sequence[str] = ("arxhk",)
    samples: int = 20000
    datasets: int = 7
    epsilon: str = "auto"
    noise_weight: str = "1"
    epsilon_grid: Sequence[float] = EPSILON_GRID
    noise_weight_grid: Sequence[float] = NOISE_WEIGHT_GRID
    eval_episodes: int = 20
    data_sensor: str | None = None
    pole_model: str = DEFAULT_POLE_MODEL
    seed: int = 0
    arxhk_variant: str = "okid"
    bags_root: str = SYSID_ROOT
    out: str = CONTROLLER_DIR
    command: str = "python scripts/synthesize.py"
    params: CartpoleParams = field(init=False)

    def __post_init__(self) -> None:
        self.params = CartpoleParams(pole_model=self.pole_model)


def sensor_weights(plan: SynthesisPlan, sensor: str, chosen: dict, eps_path: str) -> tuple[float, float]:
    """(epsilon, nu) for `sensor`; with 'auto', cross-validated once and written to eps_path."""
    nu = 1.0 if plan.noise_weight == "auto" else float(plan.noise_weight)
    if plan.epsilon == "paper":
        return PAPER_EPSILON[sensor], nu
    if plan.epsilon != "auto":
        return float(plan.epsilon), nu
    key = weights_key(sensor, plan.pole_model)
    if key not in chosen:
        nu_grid = plan.noise_weight_grid if plan.noise_weight == "auto" else [nu]
        eps, nu_best, scores = choose_weights(plan.bags_root, sensor, plan.methods, plan.samples, plan.epsilon_grid,
                                              nu_grid, plan.seed, plan.eval_episodes, plan.params,
                                              lambda it: tqdm(it, desc=f"epsilon x nu {sensor}", leave=False))
        chosen[key] = {"pole_model": plan.pole_model, "epsilon": eps, "noise_weight": nu_best, "scores": scores,
                       "methods": list(plan.methods),
                       "criterion": f"best mean reward over {plan.eval_episodes} episodes, "
                                    f"averaged over the methods' models of l0 = 1.0 data",
                       "command": plan.command}
        with open(eps_path, "w") as fh:
            json.dump(chosen, fh, indent=1)
    return chosen[key]["epsilon"], (chosen[key].get("noise_weight", 1.0) if plan.noise_weight == "auto" else nu)


def ship_cell(plan: SynthesisPlan, sensor: str, fixation_m: float, method: str, epsilon: float,
              nu: float = 1.0) -> tuple[str, dict]:
    """Ship the median-score controller of one cell and method with the weights (epsilon, nu);
    (path, record). The plan gives the bags, the budget (samples, datasets, seed), the
    validation episodes, the plant, the ARXHK route and where it goes; with plan.data_sensor
    the cell is identified on that sensor's bags instead of its own (the record says so)."""
    root, samples, datasets, seed = plan.bags_root, plan.samples, plan.datasets, plan.seed
    episodes, params, arxhk_variant = plan.eval_episodes, plan.params, plan.arxhk_variant
    data_sensor, pole = plan.data_sensor or sensor, params.pole_model
    cell = load_cell(root, data_sensor, fixation_m, pole)
    budget = min(samples, cell.samples)
    runs = []
    for k in range(datasets):
        model = identify(cell.trajs, method, fixation_m, budget, seed + k, arxhk_variant)
        d, rec = design_or_none(model, epsilon, fixation_m, nu, params)
        if d is None:
            runs.append((-1.0, k, None, None, model))
            continue
        rec["score"] = score(d.K, fixation_m, sensor, episodes, params=params) if rec["stable_with_true"] else \
            {"mean_reward": 0.0, "success_rate": 0.0}
        runs.append((rec["score"]["mean_reward"], k, d, rec, model))
    pick = pick_median(runs)
    if pick is None:
        raise RuntimeError(f"no dataset of {method} {sensor} l0={fixation_m} gave a controller")
    _, k, d, rec, model = pick
    rec["max_angle_deg"] = max_angle(d.K, fixation_m, sensor, params=params) if rec["stable_with_true"] else 0.0
    rewards = [r[0] for r in sorted(runs, key=lambda r: r[1])]
    record = {"fixation": fixation_m, "sensor": sensor, "pole_model": pole, "method": method, "samples": budget,
              "dataset": k, **rec, "mean_reward_all_datasets": rewards,
              "mean_reward_quartiles": [float(np.percentile(rewards, q)) for q in (25, 50, 75)],
              "eval_episodes": episodes, "model": model.to_dict(),
              "bags": os.path.relpath(cell_dir(root, data_sensor, fixation_m, pole), REPO_ROOT),
              "data_sensor": data_sensor, "seed": seed, "command": plan.command}
    path = os.path.join(plan.out, os.path.basename(controller_path(sensor, fixation_m, method, pole_model=pole)))
    save_controller(path, d.K, record)
    return path, record



def synthesize_cells(plan: SynthesisPlan) -> list[dict]:
    """Ship every (sensor, l0, method) of the plan; one summary dict per shipped controller.
    cell_data.MissingData (naming scripts/collect_sysid.py) before anything is computed if a
    cell's bags are absent."""
    require_cells(plan.bags_root, [(plan.data_sensor or s, f) for s in plan.sensors for f in plan.fixations],
                  plan.pole_model)
    os.makedirs(plan.out, exist_ok=True)
    eps_path = os.path.join(plan.out, "epsilon.json")
    chosen = json.load(open(eps_path)) if os.path.exists(eps_path) else {}
    results = []
    for sensor in plan.sensors:
        eps, nu = sensor_weights(plan, sensor, chosen, eps_path)
        for f in plan.fixations:
            for method in plan.methods:
                path, rec = ship_cell(plan, sensor, f, method, eps, nu)
                print(f"{method:9s} {sensor:5s} l0={f:.2f}{PLANT_SUFFIX[plan.pole_model]} eps={eps:g} nu={nu:g}: "
                      f"gamma {rec['gamma']:.1f}  ||T|| {rec['hinf_T']:.3f} (bound {rec['bound']:.3f})  reward "
                      f"{rec['score']['mean_reward']:.0f} (datasets' median {rec['mean_reward_quartiles'][1]:.0f})"
                      f"  max angle {rec['max_angle_deg']:.2f} deg  -> {os.path.relpath(path, REPO_ROOT)}",
                      file=sys.stderr)
                results.append({**{k: rec[k] for k in ("fixation", "sensor", "pole_model", "method", "samples",
                                                       "epsilon", "noise_weight", "gamma", "hinf_T", "bound",
                                                       "max_angle_deg")},
                                "mean_reward": rec["score"]["mean_reward"]})
    return results
