"""The synthesis weights per perception: epsilon (control effort) and nu (output noise).

As in the paper, epsilon is chosen by cross-validation at l0 = 1.0 per perception and then kept
for every fixation; nu (hinf_synthesis.generalized_plant; Appendix C's is 1) may be chosen
jointly with it. ``choose_weights`` scores every (epsilon, nu) of the grids in the sim with the
perception (mean reward over validation episodes, seed design.EVAL_SEED), averaged over the
methods' models of l0 = 1.0 data, and picks the best. The choice is kept in
controllers/epsilon.json under ``weights_key`` (``<sensor>`` for the point mass,
``<sensor>_rod`` for the uniform rod); ``chosen_weights`` reads it back, the paper's epsilon
and nu = 1 where nothing was chosen.
"""
from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from cartpole_sim.cells import DEFAULT_POLE_MODEL, PLANT_SUFFIX, SENSORS
from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.sysid.cell_data import load_cell
from cartpole_control.synthesis.design import design, identify, score
from cartpole_control.synthesis.hinf import CONTROLLER_DIR
from cartpole_control.synthesis.hinf_synthesis import PAPER_EPSILON

EPSILON_GRID = (1e-6, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
NOISE_WEIGHT_GRID = (1.0, 10.0, 100.0)
WEIGHTS_FILE = os.path.join(CONTROLLER_DIR, "epsilon.json")
CV_FIXATION_M = 1.0  # the paper cross-validates at l0 = 1.0


def weights_key(sensor: str, pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """epsilon.json's entry for a perception on a plant: 'true', 'depth_rod', ..."""
    return sensor + PLANT_SUFFIX[pole_model]


def read_weights(path: str = WEIGHTS_FILE) -> dict:
    """The chosen entries of epsilon.json ({} if there is no file)."""
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def chosen_weights(pole_model: str = DEFAULT_POLE_MODEL, path: str = WEIGHTS_FILE,
                   sensors: Iterable[str] = SENSORS) -> tuple[dict[str, float], dict[str, float]]:
    """({sensor: epsilon}, {sensor: nu}) of the plant, the paper's epsilon and nu = 1 where unchosen."""
    chosen = read_weights(path)
    entry = {s: chosen.get(weights_key(s, pole_model), {}) for s in sensors}
    return ({s: float(e.get("epsilon", PAPER_EPSILON[s])) for s, e in entry.items()},
            {s: float(e.get("noise_weight", 1.0)) for s, e in entry.items()})


def design_or_none(model, epsilon: float, fixation_m: float, nu: float = 1.0,
                   params: CartpoleParams = CartpoleParams()):
    """design.design, or (None, None) when no controller stabilizes the model with these weights."""
    try:
        return design(model, epsilon, fixation_m, params, noise_weight=nu)
    except RuntimeError:
        return None, None


def choose_weights(root: str, sensor: str, methods: Sequence[str], samples: int, eps_grid: Sequence[float],
                   nu_grid: Sequence[float], seed: int, episodes: int, params: CartpoleParams = CartpoleParams(),
                   progress: Callable[[Iterable], Iterable] = lambda it: it) -> tuple[float, float, list[dict]]:
    """(epsilon, nu, scores): the pair of best mean reward at l0 = 1.0 over the grids, averaged
    over the methods' models (one per method, `samples` samples, dataset seed `seed`); a design
    with no controller, or one unstable with the true plant, scores 0."""
    cell = load_cell(root, sensor, CV_FIXATION_M, params.pole_model)
    budget = min(samples, cell.samples)
    models = [identify(cell.trajs, m, CV_FIXATION_M, budget, seed) for m in methods]
    scores = []
    for eps, nu in progress([(e, n) for e in eps_grid for n in nu_grid]):
        per = {}
        for m, model in zip(methods, models):
            d, rec = design_or_none(model, eps, CV_FIXATION_M, nu, params)
            ok = d is not None and rec["stable_with_true"]
            per[m] = score(d.K, CV_FIXATION_M, sensor, episodes, params=params)["mean_reward"] if ok else 0.0
        scores.append({"epsilon": eps, "noise_weight": nu, "mean_reward": float(np.mean(list(per.values()))),
                       "per_method": per})
    best = max(scores, key=lambda s: s["mean_reward"])
    return best["epsilon"], best["noise_weight"], scores
