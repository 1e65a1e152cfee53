"""One cached design of the control report: identify, synthesize, check, measure the angle.

Tab. 2 and Fig. 4 (scripts/control_report.py) are tables of such designs. Each is a row with
the model's sample count, gamma, ||T||_inf with the true ZOH plant, the Theorem 1 bound, the
checks, and the maximum stabilized initial angle [deg] per test sensor (0 for a controller
unstable with the true plant). A design the method cannot make (too few samples) or that has
no stabilizing controller is a row too, with its error.

Rows are cached (result_cache) under the code that computes them (DESIGN_ROW_SOURCES) and the
input: the cell's trajectories and, for an image sensor, the CNN's weights.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cartpole_perception.estimator import model_path
from cartpole_sim.cells import DEFAULT_POLE_MODEL
from cartpole_sim.model import CartpoleParams

from .cell_data import CellData
from .design import design, identify, max_angle
from .result_cache import ResultCache, cache_key, combine, file_digest, source_digest

# The code of identification, synthesis and the checks (design.identify, design.design) ...
DESIGN_SOURCES = ("cartpole_control/design.py", "cartpole_control/hinf_synthesis.py", "cartpole_control/limits.py",
                  "cartpole_control/sysid", "cartpole_sim/model.py")
# ... and of a closed loop in the sim with a perception (design.max_angle, rollout.evaluate).
LOOP_SOURCES = ("cartpole_control/stabilized_angle.py", "cartpole_control/rollout.py", "cartpole_control/hinf.py",
                "cartpole_sim/simulation.py", "cartpole_sim/physics.py", "cartpole_sim/episode.py",
                "cartpole_sim/camera.py", "cartpole_sim/fixation.py", "cartpole_sim/urdf.py",
                "cartpole_perception/estimator.py", "cartpole_perception/cnn.py")
DESIGN_ROW_SOURCES = DESIGN_SOURCES + LOOP_SOURCES + ("cartpole_control/design_rows.py",)


def perception_digest(sensors: Sequence[str], fixation_m: float) -> list[str]:
    """Digests of the CNN weights the image sensors among `sensors` run (none for true z)."""
    return [file_digest(model_path(s, fixation_m)) for s in sensors if s != "true"]


def design_key(method: str, data_sensor: str, fixation_m: float, samples: int | None,
               trajectories: int | None, dataset: int, epsilon: float, nu: float, sensors: Sequence[str],
               iterations: int, pole_model: str = DEFAULT_POLE_MODEL,
               force_limit_n: float = CartpoleParams.force_limit_n) -> str:
    """What a design row is, without its code and data digests; a force limit other than the
    actuator's [N] (the angles' trials) ends it ('|F inf': none)."""
    limit = "" if force_limit_n == CartpoleParams.force_limit_n else f"|F {force_limit_n:g}"
    return (f"design|{pole_model}|{method}|{data_sensor}|{fixation_m:.2f}|{samples}|{trajectories}|{dataset}"
            f"|eps{epsilon:g}|nu{nu:g}|{','.join(sensors)}|it{iterations}{limit}")


def design_row(cache: ResultCache, cell: CellData, method: str, fixation_m: float, samples: int | None,
               dataset: int, epsilon: float, sensors: Sequence[str], data_sensor: str, iterations: int = 10,
               trajectories: int | None = None, nu: float = 1.0,
               params: CartpoleParams = CartpoleParams()) -> dict:
    """One design (cached) on `cell`'s data: `samples` random samples of dataset seed `dataset`,
    or, with `trajectories`, that many whole trajectories (a random permutation seeded by
    `dataset`; Tab. 2); the angle [deg] of the controller with each of `sensors`, its force
    clamped to params.force_limit_n [N] in those trials (math.inf: not clamped)."""
    what = design_key(method, data_sensor, fixation_m, samples, trajectories, dataset, epsilon, nu, sensors,
                      iterations, params.pole_model, params.force_limit_n)
    key = cache_key(what, source_digest(DESIGN_ROW_SOURCES),
                    combine(cell.digest, *perception_digest(sensors, fixation_m)))
    row = cache.get(key)
    if row is not None:
        return row
    data = cell.trajs
    if trajectories is not None:
        idx = np.random.default_rng(dataset).permutation(len(data))[:trajectories]
        data, samples = [data[i] for i in idx], None
    row = {"key": key, "fixation": fixation_m, "pole_model": params.pole_model,
           "force_limit_n": params.force_limit_n, "method": method,
           "data_sensor": data_sensor, "samples": samples, "dataset": dataset, "epsilon": epsilon,
           "noise_weight": nu, "iterations": iterations}
    try:
        model = identify(data, method, fixation_m, samples, dataset)
    except ValueError as e:  # too few samples for the method (N4SID's horizon 10 needs 40 windows)
        return cache.put({**row, "gamma": None, "hinf_T": None, "bound": None, "error": str(e), "angles": {}})
    row["samples"] = model.provenance["samples"]
    try:
        d, rec = design(model, epsilon, fixation_m, params, noise_weight=nu)
    except RuntimeError as e:  # no stabilizing controller for this model
        return cache.put({**row, "gamma": None, "hinf_T": None, "bound": None, "error": str(e),
                          "angles": {s: 0.0 for s in sensors}})
    row.update({k: rec[k] for k in ("gamma", "hinf_T", "bound", "stable_with_model", "stable_with_true")})
    row["angles"] = {s: (max_angle(d.K, fixation_m, s, iterations, params=params) if rec["stable_with_true"]
                         else 0.0) for s in sensors}
    return cache.put(row)
