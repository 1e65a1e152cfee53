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

Delay, and what Theorem 1 leaves out in discrete time (``sampled_bound``, issue 34). A sampled
loop answers at the earliest one period late, and a pipeline d periods late multiplies the plant
by z^-d: the loop P K then has relative degree r = r0 + d (r0 = 1 for the ZOH cartpole: C B != 0;
2 for Euler), so T = O(z^-r) at infinity, where in discrete time a zero is non-minimum-phase
(outside the unit circle). With T(p) = 1 at an unstable pole p, T(q_k) = 0 at the unstable zeros
and b_k the Blaschke factors of the exterior of the unit disc (b_k(q_k) = 0, |b_k| = 1 on the
circle), F = z^r T / prod_k b_k is analytic outside the disc and bounded at infinity; the maximum
modulus principle gives

    ||T||_inf = sup |F| on the circle >= |F(p)| = |p|^r * prod_k 1 / |b_k(p)| = |p|^r * Theorem 1.

Theorem 1 is the r = 0 case. |p|^d = exp(p_c d tau) with p_c the continuous pole: the sampled
form of the continuous-time bound for a RHP pole with a time delay theta, ||T|| >=
exp(p_c theta) prod_k |q_k + p_c| / |q_k - p_c| (Skogestad & Postlethwaite 2005, Multivariable
Feedback Control, 2nd ed., Ch. 5; in discrete time a delay is a zero at infinity: Seron,
Braslavsky & Goodwin 1997, Fundamental Limitations in Filtering and Control, Ch. 5). The bound is
tight for one unstable pole when no pole sits on the unit circle (``achievable_T`` reaches it
to 0.1% with the cart's poles at 1 moved inside); the cart's double pole at 1 makes it an
infimum approached only as the control weight goes to 0 (test/test_delay.py).
"""
from __future__ import annotations

import control
import numpy as np

from cartpole_sim.plant.model import CartpoleParams, euler_discretization, output_matrix, zoh_discretization

from cartpole_control.synthesis.hinf_synthesis import _sb10dd, closed_loop, hinf_norm, is_stable, lft_lower
from cartpole_control.sysid.linear_model import delay_augment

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


def relative_degree(sys: control.StateSpace, tol: float = 1e-12) -> int:
    """The smallest r with a nonzero Markov parameter C A^(r-1) B (0 where D != 0) of a SISO
    discrete system: the periods a force takes to reach the output."""
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    if np.any(np.abs(D) > tol):
        return 0
    scale = max(np.linalg.norm(C) * np.linalg.norm(B), tol)
    M = B
    for r in range(1, A.shape[0] + 1):
        if np.linalg.norm(C @ M) > tol * scale:
            return r
        M = A @ M
    raise ValueError("the system's output does not depend on its input")


def delayed(sys: control.StateSpace, periods: int) -> control.StateSpace:
    """z^-d sys: the same discrete system driven d periods late (sysid/linear_model.delay_augment;
    a controller's feedthrough D goes onto the oldest input)."""
    return control.ss(*delay_augment(sys.A, sys.B, sys.C, periods, D=sys.D), sys.dt)


def sampled_bound(poles, zeros, relative_degree: int, delay: int = 0) -> float:
    """The lower bound on ||T||_inf of a sampled loop whose plant reaches its output after
    `relative_degree` periods and answers `delay` periods late: max over the unstable poles of
    |p|^(r0 + d) times that pole's Theorem 1 product (module docstring)."""
    if relative_degree < 0 or delay < 0:
        raise ValueError(f"relative degree and delay must be >= 0, got {relative_degree}, {delay}")
    p = [complex(x) for x in poles if abs(x) > UNSTABLE]
    q = [complex(x) for x in zeros if abs(x) > UNSTABLE and np.isfinite(abs(x))]
    best = 1.0
    for pi in p:
        prod = abs(pi) ** (relative_degree + delay)
        for qk in q:
            a, b = 1 / pi, 1 / qk
            prod *= abs(1 - np.conj(a) * b) / abs(a - b) if abs(a - b) > 0 else np.inf
        best = max(best, prod)
    return float(best)


def achievable_T(plant: control.StateSpace, control_weight: float = 1e-4, state_weight: float = 1e-4,
                 rtol: float = 1e-4) -> float:
    """The smallest ||T||_inf an H-infinity controller reaches on `plant` (a numerical check of
    the bounds): gamma bisected for the regulated output [y; w_u u] against the measurement noise
    and a small state disturbance w_x x, with SB10DD (hinf_synthesis); ||T||_inf of the best
    controller closed with `plant`. It tends to the infimum from above as both weights go to 0."""
    A, B, C = (np.asarray(m, float) for m in (plant.A, plant.B, plant.C))
    n = A.shape[0]
    P = control.ss(A, np.hstack([state_weight * np.eye(n), np.zeros((n, 1)), B]),
                   np.vstack([C, np.zeros((1, n)), C]),
                   np.block([[np.zeros((2, n + 1)), np.array([[0.0], [control_weight]])],
                             [np.zeros((1, n)), np.ones((1, 1)), np.zeros((1, 1))]]), plant.dt)
    lo, hi, best = 1.0, 1e4, None
    while hi / lo > 1 + rtol:
        mid = np.sqrt(lo * hi)
        K = _sb10dd(P, mid)
        if K is not None and is_stable(lft_lower(P, K)) and hinf_norm(lft_lower(P, K), 1500) <= mid * (1 + 1e-6):
            hi, best = mid, K
        else:
            lo = mid
    if best is None:
        raise RuntimeError("no stabilizing controller found with ||T||_inf < 1e4")
    T = closed_loop(plant, best)
    return hinf_norm(T, 8000) if is_stable(T) else float("inf")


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
