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
from dataclasses import dataclass

import numpy as np

from cartpole_perception.estimator import model_path
from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.sysid.cell_data import CellData
from cartpole_control.synthesis.design import design, identify, max_angle
from cartpole_control.studies.result_cache import ResultCache, cache_key, combine, file_digest, source_digest

# The code of identification, synthesis and the checks (design.identify, design.design) ...
DESIGN_SOURCES = ("cartpole_control/synthesis/design.py", "cartpole_control/synthesis/hinf_synthesis.py", "cartpole_control/synthesis/limits.py",
                  "cartpole_control/sysid", "cartpole_sim/plant/model.py")
# ... and of a closed loop in the sim with a perception (design.max_angle, rollout.evaluate).
LOOP_SOURCES = ("cartpole_control/evaluation/stabilized_angle.py", "cartpole_control/evaluation/rollout.py", "cartpole_control/synthesis/hinf.py",
                "cartpole_sim/plant/simulation.py", "cartpole_sim/plant/physics.py", "cartpole_sim/plant/episode.py",
                "cartpole_sim/plant/camera.py", "cartpole_sim/plant/fixation.py", "cartpole_sim/plant/urdf.py",
                "cartpole_perception/estimator.py", "cartpole_perception/cnn.py")
DESIGN_ROW_SOURCES = DESIGN_SOURCES + LOOP_SOURCES + ("cartpole_control/studies/design_rows.py",)


def perception_digest(sensors: Sequence[str], fixation_m: float) -> list[str]:
    """Digests of the CNN weights the image sensors among `sensors` run (none for true z)."""
    return [file_digest(model_path(s, fixation_m)) for s in sensors if s != "true"]


@dataclass(frozen=True)
class DesignSpec:
    """What one design row is: `method` identified on `samples` random samples of dataset seed
    `dataset` of the `data_sensor` bags at l0 = `fixation_m` [m] (or, with `trajectories`, that
    many whole trajectories, a random permutation seeded by `dataset`: Tab. 2), closed with the
    weights (epsilon, nu), and its maximum stabilized angle [deg] measured with each of
    `sensors` in `iterations` bisection steps on the plant `params`, the force clamped to
    params.force_limit_n [N] in those trials (math.inf: not clamped)."""

    method: str
    fixation_m: float
    samples: int | None
    dataset: int
    epsilon: float
    sensors: tuple[str, ...]
    data_sensor: str
    iterations: int = 10
    trajectories: int | None = None
    nu: float = 1.0
    params: CartpoleParams = CartpoleParams()

    def __post_init__(self) -> None:
        object.__setattr__(self, "sensors", tuple(self.sensors))

    def key(self) -> str:
        """The row's key without its code and data digests; a force limit other than the
        actuator's [N] ends it ('|F inf': none)."""
        limit = "" if self.params.force_limit_n == CartpoleParams.force_limit_n else f"|F {self.params.force_limit_n:g}"
        return (f"design|{self.params.pole_model}|{self.method}|{self.data_sensor}|{self.fixation_m:.2f}"
                f"|{self.samples}|{self.trajectories}|{self.dataset}|eps{self.epsilon:g}|nu{self.nu:g}"
                f"|{','.join(self.sensors)}|it{self.iterations}{limit}")


def design_row(cache: ResultCache, cell: CellData, spec: DesignSpec) -> dict:
    """One design (cached) on `cell`'s data, as `spec` says."""
    method, fixation_m, samples, dataset = spec.method, spec.fixation_m, spec.samples, spec.dataset
    epsilon, nu, sensors, params, iterations = spec.epsilon, spec.nu, spec.sensors, spec.params, spec.iterations
    key = cache_key(spec.key(), source_digest(DESIGN_ROW_SOURCES),
                    combine(cell.digest, *perception_digest(sensors, fixation_m)))
    row = cache.get(key)
    if row is not None:
        return row
    data = cell.trajs
    if spec.trajectories is not None:
        idx = np.random.default_rng(dataset).permutation(len(data))[:spec.trajectories]
        data, samples = [data[i] for i in idx], None
    row = {"key": key, "fixation": fixation_m, "pole_model": params.pole_model,
           "force_limit_n": params.force_limit_n, "method": method,
           "data_sensor": spec.data_sensor, "samples": samples, "dataset": dataset, "epsilon": epsilon,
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
