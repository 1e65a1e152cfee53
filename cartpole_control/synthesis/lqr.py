"""Discrete LQR on the true ZOH model: the oracle baseline that reads the full state.

It uses ground truth the real controllers never see, so it bounds what a state-feedback
controller achieves and closes the loop before perception and learned controllers exist.
"""
from __future__ import annotations

import control
import numpy as np

from cartpole_sim.plant.model import CartpoleParams, zoh_discretization

DEFAULT_Q = (10.0, 1.0, 100.0, 1.0)  # weights on h [m], h' [m/s], theta [rad], theta' [rad/s]
DEFAULT_R = 0.1  # weight on u [N]


def lqr_gain(params: CartpoleParams = CartpoleParams(), q=DEFAULT_Q, r: float = DEFAULT_R) -> np.ndarray:
    """K (1 x 4) such that u = -K x minimizes sum x'Qx + r u^2 on the ZOH model."""
    A, B = zoh_discretization(params)
    K, _, _ = control.dlqr(A, B, np.diag(q), np.array([[r]]))
    return np.asarray(K)


class LqrController:
    """u = -K x, saturated at the actuator limit."""

    def __init__(self, params: CartpoleParams = CartpoleParams()) -> None:
        self.K = lqr_gain(params)
        self.limit = params.force_limit_n

    def reset(self) -> None:
        pass  # static state feedback: nothing to forget

    def act(self, state) -> float:
        u = -float((self.K @ np.asarray(state, dtype=float))[0])
        return float(np.clip(u, -self.limit, self.limit))
