"""Full-state least squares (paper Sec. 3.2): min sum_t ||x_{t+1} - A x_t - B u_t||^2.

The output map is not identified but set from the geometry, C = [1, 0, l0, 0], so that
z = h + l0 theta (the linearized fixation depth).
"""
from __future__ import annotations

import numpy as np

from cartpole_sim.plant.model import CONTROL_PERIOD_S, output_matrix

from cartpole_control.sysid.linear_model import LinearModel
from cartpole_control.sysid.trajectories import Trajectory, total_samples


def fit(trajs: list[Trajectory], fixation_m: float, dt_s: float = CONTROL_PERIOD_S) -> LinearModel:
    X, U, Xn = [], [], []
    for t in trajs:
        ok = np.isfinite(t.u[:-1])
        X.append(t.state[:-1][ok])
        U.append(t.u[:-1][ok])
        Xn.append(t.state[1:][ok])
    X, U, Xn = np.concatenate(X), np.concatenate(U), np.concatenate(Xn)
    if len(X) < 5:
        raise ValueError(f"full-state least squares needs at least 5 transitions, got {len(X)}")
    reg = np.column_stack([X, U])  # (N, 5)
    theta, *_ = np.linalg.lstsq(reg, Xn, rcond=None)  # (5, 4): Xn = reg @ theta
    A, B = theta[:4].T, theta[4:].T
    return LinearModel(A, B, output_matrix(fixation_m), dt_s, "fullstate",
                       {"samples": total_samples(trajs), "transitions": int(len(X)),
                        "trajectories": len(trajs), "fixation_m": float(fixation_m)})
