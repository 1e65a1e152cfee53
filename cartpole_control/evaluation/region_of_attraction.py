"""The region of attraction of a controller, measured the same way for every family (issue 35).

From rest at the initial states of a grid over the cart position h [m] and the pole angle
theta [rad] (h' = theta' = 0), a trial succeeds when the controller keeps the cartpole within
the episode limits for the whole episode (500 steps), in-process on the same Simulation and
perception (FixationEstimator) as the graph. The grid's results give:

- ``max_angle_deg``: the largest |theta0| at h0 = 0 from which every smaller grid angle (both
  signs) succeeds as well: the region's slice along theta, counted without the monotone
  assumption of the paper's bisection (evaluation/stabilized_angle.py);
- ``area``: the share of the grid's (h0, theta0) cells that succeed (1: the whole grid), and
  ``area_m_deg``: the same as an area in m x deg (the grid's cell size times the successes).

Plain functions; the controller is any reset()/act(z) object.
"""
from __future__ import annotations

import math

import numpy as np

from cartpole_sim.plant.simulation import Simulation

from cartpole_control.evaluation.rollout import run_episode

ANGLES_DEG = tuple(np.round(np.arange(-14.0, 14.01, 2.0), 6))  # theta0 [deg] of the default grid
POSITIONS_M = (-0.4, -0.2, 0.0, 0.2, 0.4)  # h0 [m] of the default grid


def survival_grid(sim: Simulation, controller, estimator, positions_m=POSITIONS_M, angles_deg=ANGLES_DEG,
                  progress=None) -> np.ndarray:
    """(len(positions), len(angles)) array of steps survived from (h0, 0, theta0, 0)."""
    out = np.zeros((len(positions_m), len(angles_deg)), dtype=int)
    for i, h in enumerate(positions_m):
        for j, a in enumerate(angles_deg):
            out[i, j] = run_episode(sim, controller, estimator, [float(h), 0.0, math.radians(float(a)), 0.0])
            if progress:
                progress()
    return out


def summarize(steps: np.ndarray, positions_m, angles_deg, full_steps: int) -> dict:
    """max_angle_deg, area and area_m_deg of a survival grid (see the module's docstring)."""
    ok = np.asarray(steps) >= full_steps
    positions_m, angles_deg = np.asarray(positions_m, float), np.asarray(angles_deg, float)
    max_angle = 0.0
    centre = np.flatnonzero(np.isclose(positions_m, 0.0))
    if len(centre):
        row = ok[centre[0]]
        for a in np.unique(np.abs(angles_deg)):  # ascending: stop at the first angle that fails
            if not row[np.isclose(np.abs(angles_deg), a)].all():
                break
            max_angle = float(a)
    dh = float(np.diff(positions_m).mean()) if len(positions_m) > 1 else 1.0
    da = float(np.diff(angles_deg).mean()) if len(angles_deg) > 1 else 1.0
    return {"max_angle_deg": max_angle, "area": float(ok.mean()), "area_m_deg": float(ok.sum() * dh * da),
            "successes": int(ok.sum()), "trials": int(ok.size)}


def region_of_attraction(sim: Simulation, controller, estimator, positions_m=POSITIONS_M,
                         angles_deg=ANGLES_DEG, progress=None) -> dict:
    """The grid's survival (steps, lists) and its summary."""
    steps = survival_grid(sim, controller, estimator, positions_m, angles_deg, progress)
    return {"positions_m": [float(h) for h in positions_m], "angles_deg": [float(a) for a in angles_deg],
            "steps": steps.tolist(), **summarize(steps, positions_m, angles_deg, sim.rules.max_steps)}
