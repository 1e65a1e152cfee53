"""From recorded data to a checked H-infinity controller: identify, synthesize, check, measure.

The steps of Sec. 3.2 and Appendix E as plain functions, shared by scripts/identify.py,
scripts/synthesize.py and scripts/control_report.py:

  identify()  a model from a random sample budget of trajectories (one "dataset");
  design()    H-infinity synthesis on it, checked for internal stability with the model and
              with the true ZOH linearization, with gamma, ||T||_inf (true plant) and the
              Theorem 1 bound side by side;
  max_angle() the maximum stabilized initial angle, in-process on the project's sim and
              perception (the same FixationEstimator the perception node runs);
  score()     mean reward and success rate over episodes from the paper's initial states.
"""
from __future__ import annotations

import numpy as np

from cartpole_perception.estimator import FixationEstimator
from cartpole_sim.cells import METHODS
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.simulation import Simulation

from cartpole_control.synthesis import hinf_synthesis as hs
from cartpole_control.synthesis.hinf import HinfController
from cartpole_control.evaluation.rollout import evaluate
from cartpole_control.synthesis.limits import discrete_plant, poles_and_zeros, theorem1_bound
from cartpole_control.evaluation.stabilized_angle import max_stabilized_angle_deg
from cartpole_control.sysid import arxhk, fullstate, n4sid
from cartpole_control.sysid.linear_model import LinearModel
from cartpole_control.sysid.trajectories import Trajectory, take_budget



def identify(trajs: list[Trajectory], method: str, fixation_m: float, samples: int | None,
             seed: int, arxhk_variant: str = arxhk.VARIANTS[0]) -> LinearModel:
    """Fit `method` on a random budget of `samples` samples (all when None), seeded;
    `arxhk_variant` is the ARXHK route (sysid/arxhk.py: "okid" or "appendix_b")."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if arxhk_variant not in arxhk.VARIANTS:
        raise ValueError(f"ARXHK variant must be one of {arxhk.VARIANTS}, got {arxhk_variant!r}")
    data = trajs if samples is None else take_budget(trajs, samples, np.random.default_rng(seed))
    if method == "fullstate":
        model = fullstate.fit(data, fixation_m)
    elif method == "arxhk":
        model = arxhk.fit(data, variant=arxhk_variant)
    else:
        model = n4sid.fit(data)
    model.provenance.update({"dataset_seed": int(seed), "budget": samples, "fixation_m": float(fixation_m)})
    return model


def design(model: LinearModel, epsilon: float, fixation_m: float,
           params: CartpoleParams = CartpoleParams(), noise_weight: float = 1.0) -> tuple[hs.HinfDesign, dict]:
    """Synthesize and check; the record holds gamma, ||T||_inf (true ZOH plant) and the bound.
    noise_weight: the output-noise weight nu of hinf_synthesis.generalized_plant."""
    d = hs.synthesize(model, epsilon, noise_weight=noise_weight)
    checks = hs.check(d, model, discrete_plant(fixation_m, params, "zoh"))
    bound = theorem1_bound(*poles_and_zeros(fixation_m, params, "zoh"))
    record = {"epsilon": float(epsilon), "noise_weight": float(noise_weight), "gamma": d.gamma, "hinf_T": checks["hinf_T_true"],
              "hinf_T_model": checks["hinf_T_model"], "bound": bound,
              "stable_with_model": checks["stable_with_model"], "stable_with_true": checks["stable_with_true"],
              "synthesis_s": d.synthesis_s, "synthesis": d.info,
              "model_poles": [[float(p.real), float(p.imag)] for p in model.poles()],
              "model_zeros": [[float(q.real), float(q.imag)] for q in model.zeros()]}
    return d, record


EVAL_SEED = 12345  # episodes for choosing epsilon and the shipped dataset (sweeps use others)


def score(K, fixation_m: float, sensor: str, episodes: int = 20, seed: int = EVAL_SEED,
          estimator: FixationEstimator | None = None, params: CartpoleParams = CartpoleParams()) -> dict:
    """Mean reward and success rate of controller K in-process, `sensor` perception, on the
    plant of `params` (its pole model)."""
    sim = Simulation(params, fixation_m=fixation_m, seed=seed, render=() if sensor == "true" else (sensor,))
    try:
        est = estimator or FixationEstimator(sensor, fixation_m)
        ctrl = HinfController(K.A, K.B, K.C, K.D, sim.params.force_limit_n)
        out = evaluate(sim, ctrl, est, episodes)
        out.pop("rewards")
        return out
    finally:
        sim.close()


def max_angle(K, fixation_m: float, sensor: str, iterations: int = 10,
              estimator: FixationEstimator | None = None, params: CartpoleParams = CartpoleParams()) -> float:
    """Maximum stabilized initial angle [deg] of controller K, in-process with `sensor`, on the
    plant of `params`."""
    sim = Simulation(params, fixation_m=fixation_m, render=() if sensor == "true" else (sensor,))
    try:
        est = estimator or FixationEstimator(sensor, fixation_m)
        ctrl = HinfController(K.A, K.B, K.C, K.D, sim.params.force_limit_n)
        return max_stabilized_angle_deg(sim, ctrl, est, iterations)
    finally:
        sim.close()
