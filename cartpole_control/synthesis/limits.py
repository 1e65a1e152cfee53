"""Fundamental limits of the perception-based cartpole (paper Sec. 2 and Theorem 1).

For the force-to-z map P(z) of a discretized linearization, Theorem 1 (Doyle et al. 2013,
Ch. 6) bounds the complementary sensitivity of any internally stabilizing controller:

    ||T||_inf >= max_i prod_k | (1 - conj(a_i) b_k) / (a_i - b_k) |,  a_i = 1/p_i, b_k = 1/q_k,

over the unstable poles p_i and unstable zeros q_k (|.| > 1), the Blaschke form of the
paper's max_i prod_k |(1 - p_i^-1 q_k^-1) / (p_i^-1 - q_k^-1)| (the same for real p and q;
one of each gives |pq - 1| / |p - q|). With no unstable zero the bound is 1.

Two discretizations (tau = 0.02 s): the paper's forward Euler, and the exact zero-order hold
that the simulator and every sampled controller face, which adds sampling zeros (one near
-9.9 at l0 = 1, outside the unit circle: the ZOH bound exceeds 1 even with the whole pole seen).
"""
from __future__ import annotations

import control
import numpy as np

from cartpole_sim.plant.model import CartpoleParams, euler_discretization, output_matrix, zoh_discretization

DISCRETIZATIONS = ("euler", "zoh")
UNSTABLE = 1.0 + 1e-9  # |lambda| above this is unstable (a marginal pole at 1 is not)


def discrete_plant(fixation_m: float, params: CartpoleParams = CartpoleParams(),
                   discretization: str = "zoh") -> control.StateSpace:
    """The discrete force-to-z system (A, B, C = [1, 0, l0, 0], D = 0) at period tau."""
    if discretization not in DISCRETIZATIONS:
        raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, got {discretization!r}")
    A, B = (zoh_discretization if discretization == "zoh" else euler_discretization)(params)
    return control.ss(A, B, output_matrix(fixation_m), 0, params.control_period_s)


def poles_and_zeros(fixation_m: float, params: CartpoleParams = CartpoleParams(),
                    discretization: str = "zoh") -> tuple[np.ndarray, np.ndarray]:
    sys = discrete_plant(fixation_m, params, discretization)
    return np.sort_complex(control.poles(sys)), np.sort_complex(control.zeros(sys))


def theorem1_bound(poles, zeros) -> float:
    """Lower bound on ||T||_inf from the unstable poles and zeros (1 without unstable zeros)."""
    p = [complex(x) for x in poles if abs(x) > UNSTABLE]
    q = [complex(x) for x in zeros if abs(x) > UNSTABLE and np.isfinite(abs(x))]
    if not p or not q:
        return 1.0
    best = 0.0
    for pi in p:
        a = 1 / pi
        prod = 1.0
        for qk in q:
            b = 1 / qk
            prod *= abs(1 - np.conj(a) * b) / abs(a - b) if abs(a - b) > 0 else np.inf
        best = max(best, prod)
    return float(best)


def limits_table(fixations, pole_models=("point_mass",), discretizations=DISCRETIZATIONS) -> list[dict]:
    """One row per (l0, pole model, discretization): poles, zeros and the Theorem 1 bound."""
    rows = []
    for l0 in fixations:
        for pm in pole_models:
            params = CartpoleParams(pole_model=pm)
            for d in discretizations:
                poles, zeros = poles_and_zeros(l0, params, d)
                rows.append({"fixation": float(l0), "pole_model": pm, "discretization": d,
                             "poles": [_num(x) for x in poles], "zeros": [_num(x) for x in zeros],
                             "bound": theorem1_bound(poles, zeros)})
    return rows


def _num(x):
    """A real number as float, a complex one as [re, im] (JSON has no complex)."""
    x = complex(x)
    return float(x.real) if abs(x.imag) < 1e-12 else [float(x.real), float(x.imag)]
