"""Maximum stabilized initial angle by bisection (paper Tab. 2 and Appendix E).

All initial states zero but the pole angle theta0; a trial succeeds when the controller keeps
the cartpole within the episode limits for the whole episode (500 steps). The search bisects
theta0 on [0, 15 deg] (15 deg is the failure limit itself), assuming success is monotone in
|theta0| - which holds near the boundary of a region of attraction, not in general; the
result is therefore "the largest angle of a monotone search", as in the paper.

Runs in-process on the same Simulation and perception (FixationEstimator) as the graph.
"""
from __future__ import annotations

import math

from cartpole_sim.plant.simulation import Simulation

from cartpole_control.evaluation.rollout import run_episode

LIMIT_DEG = 15.0


def survives(sim: Simulation, controller, estimator, theta0_rad: float) -> int:
    """Steps survived from (0, 0, theta0, 0) under controller on the estimator's z."""
    return run_episode(sim, controller, estimator, [0.0, 0.0, theta0_rad, 0.0])


def max_stabilized_angle_deg(sim: Simulation, controller, estimator, iterations: int = 10,
                             side: int = 1) -> float:
    """Largest theta0 [deg] (of one sign, `side`) from which the controller survives; 0 if none."""
    full = sim.rules.max_steps
    lo, hi = 0.0, LIMIT_DEG
    if survives(sim, controller, estimator, side * math.radians(1e-3)) < full:
        return 0.0
    for _ in range(iterations):
        mid = (lo + hi) / 2
        if survives(sim, controller, estimator, side * math.radians(mid)) >= full:
            lo = mid
        else:
            hi = mid
    return lo
