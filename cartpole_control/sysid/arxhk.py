"""ARXHK (paper Sec. 3.2, Appendix B): ARX least squares of order p, then Ho-Kalman to order n.

Two variants, chosen by name (``fit(..., variant=...)``, ``VARIANTS``). Both start from the
same ARX fit and differ in what Ho-Kalman is applied to.

1. ARX (both). Over all trajectories, least squares for the strictly causal predictor

       z_t = sum_{k=1..p} g_z[k] z_{t-k} + g_u[k] u_{t-k},

   optionally with a ridge penalty ``ridge * ||g||^2`` (0 in the paper).

"appendix_b": the appendix as written (and as the paper's sysid.py runs it).

2. The ARX coefficients are the Markov parameters of an observer of the plant,
   x+ = Atilde x + B u + L z, z = C x with Atilde = A - L C, assumed stable:

       M_k = C Atilde^(k-1) [B  L] = [g_u[k], g_z[k]],   k = 1..p.

   (The appendix's regressor lists z before u and its Hankel blocks put B before L; the blocks
   are read by their meaning, [B L], as the paper's code does.)
3. The zero-padded block Hankel matrix, p block rows by p block columns (p x 2p): block (i, j)
   (1-based) is M_{p+i-j} for j >= i and 0 below the diagonal, where the power of Atilde is p
   or more and C Atilde^p [B L] ~ 0 is assumed:

       H = [ M_p  M_{p-1} ... M_1 ;  0  M_p ... M_2 ;  ... ;  0 ... 0  M_p ]
         ~ O Ctr,  O = [C; C Atilde; ...; C Atilde^(p-1)],
                   Ctr = [Atilde^(p-1) [B L], ..., Atilde [B L], [B L]].

4. Ho-Kalman: a rank-n SVD H ~ (U S^1/2)(S^1/2 V') =: O~ Ctr~; C = O~(1, :), [B L] = the last
   block column of Ctr~, Atilde solves O~(1:p-1, :) Atilde = O~(2:p, :) by least squares, and
   A = Atilde + L C.

"okid": the plant's Markov parameters instead of the observer's.

2'. Every ARX solution with the same input-output map has the same plant Markov parameters
    h_k = C A^(k-1) B, the impulse response of g_u(q) / (1 - g_z(q)) (the OKID recursion of
    Juang, Phan, Horta and Longman 1993): h_k = g_u[k] + sum_{j=1..min(k-1, p)} g_z[j] h_{k-j}.
3'. Ho-Kalman on their Hankel matrix H[i, j] = h_{i+j+1} (i < K/2, j <= K/2, K = ``markov``
    parameters, default 100): C the first row of O, B the first column of Ctr, A from the shift.

"integrators": the cart's double integrator as a known factor (a departure from the paper, a
physical prior; it does not make the loop stable here: reports/control/arxhk_candidates.md).

1''. The ARX (1 - q^-1)^2 A2(q) z = B(q) u: A2 of order p - 2 and B of order p fitted on the
     second difference of z, so that A(q) = (1 - q^-1)^2 A2(q) has two roots at q = 1 exactly.
2''. Its order-p companion realization reduced to n with the modes |q| >= 1 kept as they are
     and the stable part balanced-truncated to the rest (reduction.py), so that the
     integrators (and the unstable pendulum pole) stay where the fit put them.

``input_lag`` (every variant): the first lag of u in the ARX; 2 holds C B = 0. The plant's
first Markov parameter is ~1e-9 m/N (its continuous relative degree is 4 at the point mass),
and an ARX that fits it freely can put zeros anywhere (same report).

Why "okid" and "appendix_b". With noise-free z an ARX of order 10 over-fits a 4-state plant: the least-squares
solution is not unique and the observer it picks (minimum norm) need not have C Atilde^p ~ 0,
which the appendix's zero padding assumes; the plant Markov parameters are the same for every
exact solution, so "okid" is exact there. With K = 100 the 6 extra, nearly cancelling ARX poles
(|q| ~ 0.9 on the sim's data) have decayed in the Hankel matrix (0.9^50 ~ 0.005). What each
variant gives on the sim's data, one change at a time: reports/control/arxhk_study.md.

Scaling. One step of force moves z by about 1e-5 m per N. With ``scale=True`` the fit runs on
u / std(u) and z / std(z) and B, C (and L) are scaled back afterwards; for "okid" that is a
change of units only, for "appendix_b" it changes which directions the rank-n truncation keeps
(the Hankel matrix mixes B and L columns) and the realization's state coordinates. The paper's
code fits raw z [m] and u [N] (``scale=False``).

Units: A is one step of dt_s; B [m/N per state unit], C [m per state unit], L [1].
"""
from __future__ import annotations

import numpy as np

from cartpole_sim.plant.model import CONTROL_PERIOD_S

from cartpole_control.sysid.linear_model import LinearModel
from cartpole_control.sysid.reduction import reduce_keeping_unstable
from cartpole_control.sysid.trajectories import Trajectory, total_samples

DEFAULT_P, DEFAULT_N = 10, 4  # paper Sec. 3.2
DEFAULT_MARKOV = 100  # okid: Markov parameters in the Hankel matrix (see "Why two")
VARIANTS = ("okid", "appendix_b", "integrators")  # the first is the default


def fit_arx(trajs: list[Trajectory], p: int = DEFAULT_P, ridge: float = 0.0, input_lag: int = 1,
            output_lags: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """ARX coefficients (g_z, g_u): g_z[k-1] multiplies z_{t-k}, k = 1..output_lags (default
    p), g_u[k-1] multiplies u_{t-k}, k = 1..p, with g_u[k-1] = 0 for k < input_lag (the paper:
    1; 2 holds C B = 0, a plant of relative degree 2 or more). ridge >= 0 adds
    ridge * ||g||^2 to the least-squares cost. Rows with a non-finite value are left out."""
    if ridge < 0:
        raise ValueError(f"ridge must be >= 0, got {ridge!r}")
    if not 1 <= input_lag <= p:
        raise ValueError(f"input_lag must be in 1..p = {p}, got {input_lag!r}")
    q = p if output_lags is None else output_lags
    rows, targets = [], []
    for t in trajs:
        z, u = t.z, t.u
        for i in range(max(p, q), len(z)):
            row = np.concatenate([z[i - q:i][::-1], u[i - p:i - input_lag + 1][::-1]])
            if not np.isfinite(z[i]) or not np.all(np.isfinite(row)):
                continue
            rows.append(row)
            targets.append(z[i])
    width = q + p - input_lag + 1
    if len(rows) < width:
        raise ValueError(f"ARX of order {p} needs at least {width} regression rows "
                         f"(trajectories longer than p = {p}), got {len(rows)}")
    X, y = np.array(rows), np.array(targets)
    if ridge > 0:
        X = np.vstack([X, np.sqrt(ridge) * np.eye(width)])
        y = np.concatenate([y, np.zeros(width)])
    g, *_ = np.linalg.lstsq(X, y, rcond=None)
    return g[:q], np.concatenate([np.zeros(input_lag - 1), g[q:]])


def second_difference(trajs: list[Trajectory]) -> list[Trajectory]:
    """Each trajectory with z replaced by (1 - q^-1)^2 z (NaN at its first two samples)."""
    out = []
    for t in trajs:
        d = np.full(len(t.z), np.nan)
        d[2:] = t.z[2:] - 2 * t.z[1:-1] + t.z[:-2]
        out.append(Trajectory(t.state, d, t.u))
    return out


def fit_arx_integrators(trajs: list[Trajectory], p: int = DEFAULT_P, ridge: float = 0.0,
                        input_lag: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(g_z, g_u) of order p whose A(q) = 1 - g_z(q) has the factor (1 - q^-1)^2: the ARX
    (1 - q^-1)^2 A2(q) z = B(q) u, fitted as A2 of order p - 2 on the second difference of z."""
    if p < 3:
        raise ValueError(f"the integrators variant needs p >= 3, got {p}")
    a2, g_u = fit_arx(second_difference(trajs), p, ridge, input_lag, output_lags=p - 2)
    A = np.convolve([1.0, -2.0, 1.0], np.concatenate([[1.0], -a2]))  # 1, -g_z[0], ..., -g_z[p-1]
    return -A[1:], g_u


def companion(g_z: np.ndarray, g_u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of order p realizing g_u(q) / (1 - g_z(q)) (observer canonical form)."""
    p = len(g_z)
    A = np.zeros((p, p))
    A[:, 0] = g_z
    A[:-1, 1:] = np.eye(p - 1)
    C = np.zeros((1, p))
    C[0, 0] = 1.0
    return A, np.asarray(g_u, float).reshape(p, 1), C


def plant_markov(g_z: np.ndarray, g_u: np.ndarray, count: int) -> np.ndarray:
    """h_1..h_count, the impulse response of g_u(q) / (1 - g_z(q)) (OKID recursion)."""
    p = len(g_z)
    h = np.zeros(count)
    for k in range(1, count + 1):
        acc = g_u[k - 1] if k <= p else 0.0
        for j in range(1, min(k - 1, p) + 1):
            acc += g_z[j - 1] * h[k - j - 1]
        h[k - 1] = acc
    return h


def ho_kalman(h: np.ndarray, n: int = DEFAULT_N, rows: int | None = None) -> tuple[np.ndarray, ...]:
    """(A, B, C, S) of order n from plant Markov parameters h_1, h_2, ... (rows x cols Hankel)."""
    rows = rows or len(h) // 2
    cols = len(h) - rows + 1
    if min(rows, cols) <= n:
        raise ValueError(f"Ho-Kalman to order {n} needs more than {2 * n} Markov parameters, got {len(h)}")
    H = np.array([[h[i + j] for j in range(cols)] for i in range(rows)])
    U, S, Vt = np.linalg.svd(H)
    root = np.sqrt(S[:n])
    O = U[:, :n] * root
    Ctr = root[:, None] * Vt[:n]
    A, *_ = np.linalg.lstsq(O[:-1], O[1:], rcond=None)
    return A, Ctr[:, :1], O[:1], S


def observer_markov(g_z: np.ndarray, g_u: np.ndarray) -> np.ndarray:
    """The observer's Markov parameters M_k = C Atilde^(k-1) [B L] = [g_u[k], g_z[k]], (p, 2)."""
    return np.column_stack([g_u, g_z])


def appendix_b_hankel(M: np.ndarray) -> np.ndarray:
    """Appendix B's zero-padded block Hankel matrix (p, 2p) of M_1..M_p (the rows of M):
    block (i, j) = M_{p+i-j} for j >= i, 0 below the block diagonal (C Atilde^p ~ 0)."""
    p = len(M)
    H = np.zeros((p, 2 * p))
    for i in range(p):
        for j in range(i, p):
            H[i, 2 * j:2 * j + 2] = M[p - 1 + i - j]
    return H


def ho_kalman_observer(M: np.ndarray, n: int = DEFAULT_N) -> tuple[np.ndarray, ...]:
    """(A, B, C, L, Atilde, S) of order n from observer Markov parameters M (p, 2) by
    Appendix B's Ho-Kalman step: rank-n SVD of appendix_b_hankel(M), A = Atilde + L C."""
    p = len(M)
    if p <= n:
        raise ValueError(f"Ho-Kalman to order {n} on the observer needs ARX order p > {n}, got {p}")
    U, S, Vt = np.linalg.svd(appendix_b_hankel(M))
    root = np.sqrt(S[:n])
    O = U[:, :n] * root
    Ctr = root[:, None] * Vt[:n]
    C = O[:1]
    B, L = Ctr[:, 2 * p - 2:2 * p - 1], Ctr[:, 2 * p - 1:]
    At, *_ = np.linalg.lstsq(O[:-1], O[1:], rcond=None)
    return At + L @ C, B, C, L, At, S


def _scales(trajs: list[Trajectory]) -> tuple[float, float]:
    z = np.concatenate([t.z for t in trajs])
    u = np.concatenate([t.u for t in trajs])
    return float(np.nanstd(z)) or 1.0, float(np.nanstd(u)) or 1.0


def fit(trajs: list[Trajectory], p: int = DEFAULT_P, n: int = DEFAULT_N, dt_s: float = CONTROL_PERIOD_S,
        markov: int = DEFAULT_MARKOV, variant: str = VARIANTS[0], scale: bool = True,
        ridge: float = 0.0, input_lag: int = 1) -> LinearModel:
    """The ARXHK model of `variant` (see the module docstring); `markov` is okid's K only."""
    if variant not in VARIANTS:
        raise ValueError(f"ARXHK variant must be one of {VARIANTS}, got {variant!r}")
    sz, su = _scales(trajs) if scale else (1.0, 1.0)
    scaled = [Trajectory(t.state, t.z / sz, t.u / su) for t in trajs]
    arx = fit_arx_integrators if variant == "integrators" else fit_arx
    g_z, g_u = arx(scaled, p, ridge, input_lag)
    info = {"variant": variant, "p": p, "n": n, "scale": bool(scale), "ridge": float(ridge),
            "input_lag": int(input_lag), "samples": total_samples(trajs), "trajectories": len(trajs),
            "z_scale_m": sz, "u_scale_n": su}
    if variant == "appendix_b":
        A, B, C, L, _, S = ho_kalman_observer(observer_markov(g_z, g_u), n)
        info["observer_gain"] = L.ravel().tolist()  # of the state as identified, z in units of sz
    elif variant == "integrators":
        A, B, C, S = reduce_keeping_unstable(*companion(g_z, g_u), n)
    else:
        A, B, C, S = ho_kalman(plant_markov(g_z, g_u, markov), n, rows=markov // 2)
        info["markov_parameters"] = markov
    info["hankel_singular_values"] = S[:n + 2].tolist()
    return LinearModel(A, B / su, C * sz, dt_s, "arxhk", info)
