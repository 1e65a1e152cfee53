"""H-infinity synthesis for the 50 Hz loop (paper Appendix C), in bounded time.

Generalized plant on an identified model (A, B, C), with disturbances on the state and the
output, w = [w_x; w_y], and regulated output r = [x; eps u]:

    x+ = A x + B u + w_x,     y = C x + nu w_y,     r = [I; 0] x + [0; eps] u.

nu (the output-noise weight, 1 in Appendix C) scales the measurement-noise channel against the
state disturbance: a larger nu makes the synthesis pay for amplifying perception error (the
w_y -> r path runs through the controller's gain), so it buys lower-gain controllers.

An H-infinity controller u = K y with ||T_rw||_inf < gamma keeps the loop stable for every
stable Delta: r -> w with ||Delta||_inf < 1 / gamma (small gain). That Delta is the
unstructured uncertainty in feedback with the model of the paper's Fig. 4: a model error
x+ = (A + dA) x + (B + dB) u, y = (C + dC) x is w_x = [dA, dB / eps] r, w_y = [dC, 0] r, so
gamma bounds the model error tolerated. The paper's code (robust_control.m) ran MATLAB's musyn
on feedback(P, H), with H a 6x6 ultidyn around every input and output of P (the force and z
included): a robust-performance problem with two blocks. Approximated with a constant D-scaling,
it changes the controllers' stabilized angles by under 3% (README, Tab. 2: paper_musyn.py), so
this module synthesizes P itself.

Bounded time. python-control 0.10.2's ``hinfsyn`` ignores the plant's sampling time and
always calls SLICOT's continuous-time routine SB10AD; on the discrete plant it ran for over
10 minutes here. SLICOT's discrete-time routine SB10DD (through slycot) computes a
controller for a given gamma in milliseconds, so ``synthesize`` bisects gamma on a log scale
with a fixed number of SB10DD calls: its time is bounded by construction. A gamma counts as
achieved only if SB10DD returns a controller, the closed loop with the model is stable, and
its H-infinity norm (on a dense frequency grid) is at most gamma.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import control
import numpy as np
import slycot

from cartpole_control.sysid.linear_model import LinearModel

PAPER_EPSILON = {"true": 5e-3, "depth": 1e-6, "rgb": 1e-6}  # Appendix E (Controller Synthesis Experimental Procedure)


def generalized_plant(model: LinearModel, epsilon: float, noise_weight: float = 1.0,
                      weighted_states: int | None = None) -> control.StateSpace:
    """P with inputs [w_x (n), w_y (1), u (1)] and outputs [x (n), eps u (1), y (1)];
    noise_weight is nu, the gain of w_y into y. With weighted_states m, w_x and the regulated x
    are the model's first m states only (a delayed model's plant states, not its register of
    past forces: LinearModel.with_input_delay)."""
    if not epsilon > 0:
        raise ValueError(f"epsilon must be positive, got {epsilon!r}")
    if not noise_weight > 0:
        raise ValueError(f"noise_weight must be positive, got {noise_weight!r}")
    A, B, C = model.A, model.B, model.C
    n = A.shape[0]
    m = n if weighted_states is None else int(weighted_states)
    if not 0 < m <= n:
        raise ValueError(f"weighted_states must be in [1, {n}], got {weighted_states!r}")
    E = np.eye(n)[:, :m]  # the weighted states
    B1 = np.hstack([E, np.zeros((n, 1))])
    C1 = np.vstack([E.T, np.zeros((1, n))])
    D11 = np.zeros((m + 1, m + 1))
    D12 = np.vstack([np.zeros((m, 1)), [[epsilon]]])
    D21 = np.hstack([np.zeros((1, m)), [[float(noise_weight)]]])
    return control.ss(A, np.hstack([B1, B]), np.vstack([C1, C]),
                      np.block([[D11, D12], [D21, np.zeros((1, 1))]]), model.dt_s)


@dataclass
class HinfDesign:
    K: control.StateSpace  # discrete controller, u = K y
    gamma: float  # ||T_rw||_inf achieved on the model
    epsilon: float
    synthesis_s: float
    info: dict = field(default_factory=dict)


def _sb10dd(P: control.StateSpace, gamma: float):
    """SB10DD's controller for one gamma, or None where it finds none."""
    A, B, C, D = (np.asarray(m, float) for m in (P.A, P.B, P.C, P.D))
    try:
        out = slycot.sb10dd(A.shape[0], B.shape[1], C.shape[0], 1, 1, gamma, A, B, C, D)
    except (slycot.exceptions.SlycotError, ValueError, ArithmeticError):
        return None
    Ak, Bk, Ck, Dk = out[1:5]
    return control.ss(Ak, Bk, Ck, Dk, P.dt)


def lft_lower(P: control.StateSpace, K: control.StateSpace) -> control.StateSpace:
    """The closed loop w -> r of P (last input u, last output y) with u = K y."""
    nw, nr = P.ninputs - 1, P.noutputs - 1
    A, B, C, D = (np.asarray(m, float) for m in (P.A, P.B, P.C, P.D))
    Ak, Bk, Ck, Dk = (np.asarray(m, float) for m in (K.A, K.B, K.C, K.D))
    B1, B2, C1, C2 = B[:, :nw], B[:, nw:], C[:nr], C[nr:]
    D11, D12, D21, D22 = D[:nr, :nw], D[:nr, nw:], D[nr:, :nw], D[nr:, nw:]
    if np.any(D22):
        raise ValueError("lft_lower expects a strictly proper P22 (D22 = 0)")
    # u = Ck xk + Dk y, y = C2 x + D21 w, xk+ = Ak xk + Bk y
    Acl = np.block([[A + B2 @ Dk @ C2, B2 @ Ck], [Bk @ C2, Ak]])
    Bcl = np.vstack([B1 + B2 @ Dk @ D21, Bk @ D21])
    Ccl = np.hstack([C1 + D12 @ Dk @ C2, D12 @ Ck])
    Dcl = D11 + D12 @ Dk @ D21
    return control.ss(Acl, Bcl, Ccl, Dcl, P.dt)


def synthesize(model: LinearModel, epsilon: float, gamma_max: float = 1e8,
               iterations: int = 40, rtol: float = 1e-3, noise_weight: float = 1.0,
               weighted_states: int | None = None) -> HinfDesign:
    """The discrete-time H-infinity controller for `model`, gamma bisected (bounded time).

    An upper gamma is found on the grid 1e2, 1e3, ... gamma_max (SB10DD can fail from poor
    conditioning at very large gamma as well as at too small a one), then bisected.
    """
    t0 = time.perf_counter()
    P = generalized_plant(model, epsilon, noise_weight, weighted_states)

    def achieved(gamma: float):
        K = _sb10dd(P, gamma)
        if K is None:
            return None
        cl = lft_lower(P, K)
        if not is_stable(cl):
            return None
        norm = hinf_norm(cl, points=1500)
        return (K, norm) if norm <= gamma * (1 + 1e-6) else None

    best, calls = None, 0
    for g in np.geomspace(1e2, gamma_max, int(round(np.log10(gamma_max))) - 1):
        best = achieved(g)
        calls += 1
        if best is not None:
            break
    if best is None:
        raise RuntimeError(f"no stabilizing H-infinity controller with gamma <= {gamma_max:g} "
                           f"(epsilon = {epsilon:g}): is the model stabilizable and detectable?")
    hi = best[1]  # an achieved norm
    lo = max(hi / 1e6, 1e-6)  # a gamma taken as too small
    for _ in range(iterations):
        if hi / lo - 1 < rtol:
            break
        mid = np.sqrt(lo * hi)
        got = achieved(mid)
        calls += 1
        if got is None:
            lo = mid
        else:
            best, hi = got, min(got[1], mid)
    K, gamma = best
    return HinfDesign(K, float(gamma), float(epsilon), time.perf_counter() - t0,
                      {"sb10dd_calls": calls, "gamma_lower": float(lo), "plant_states": model.A.shape[0],
                       "noise_weight": float(noise_weight)})


def closed_loop(plant: control.StateSpace, K: control.StateSpace) -> control.StateSpace:
    """T: measurement noise n -> z for u = K (z + n), T = P K / (1 - P K), all states kept."""
    return control.feedback(control.series(K, plant), 1, sign=1)


def is_stable(sys: control.StateSpace, margin: float = 1e-9) -> bool:
    """All eigenvalues of the (internal) state matrix strictly inside the unit circle."""
    eig = np.linalg.eigvals(np.asarray(sys.A, float))
    return bool(np.all(np.abs(eig) < 1 - margin))


def hinf_norm(sys: control.StateSpace, points: int = 4000) -> float:
    """sup over the unit circle of the largest singular value of a stable discrete system,
    on a grid log-spaced from 1e-5 rad/sample to pi (the grid misses no peak wider than its
    spacing; 4000 points resolve the cartpole loops' peaks to better than 0.1%)."""
    w = np.geomspace(1e-5, np.pi, points)
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    best = 0.0
    for zk in np.exp(1j * w):
        G = C @ np.linalg.solve(zk * np.eye(n) - A, B) + D
        best = max(best, float(np.linalg.norm(G, 2)))
    return best


def check(design: HinfDesign, model: LinearModel, true_plant: control.StateSpace) -> dict:
    """Internal stability with the model and with the true linearization, and ||T||_inf."""
    T_model = closed_loop(model.ss(), design.K)
    T_true = closed_loop(true_plant, design.K)
    stable_true = is_stable(T_true)
    return {"stable_with_model": is_stable(T_model), "stable_with_true": stable_true,
            "hinf_T_true": hinf_norm(T_true) if stable_true else float("inf"),
            "hinf_T_model": hinf_norm(T_model) if is_stable(T_model) else float("inf"),
            "controller_poles": [abs(complex(p)) for p in control.poles(design.K)]}
