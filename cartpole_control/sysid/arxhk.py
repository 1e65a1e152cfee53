"""ARXHK (paper Appendix B): ARX least squares of order p, then Ho-Kalman to order n.

1. ARX. Over all trajectories, least squares for the strictly causal predictor

       z_t = sum_{k=1..p} g_z[k] z_{t-k} + g_u[k] u_{t-k}.

2. Markov parameters. Read as an observer x+ = (A - LC) x + B u + L z, z = C x, the ARX
   coefficients are the observer's Markov parameters. The plant's own Markov parameters
   h_k = C A^(k-1) B follow from them by the OKID recursion (Juang, Phan, Horta and Longman
   1993): h_k = g_u[k] + sum_{j=1..min(k-1, p)} g_z[j] h_{k-j}, that is, the impulse
   response of the ARX transfer function g_u(q) / (1 - g_z(q)).
3. Ho-Kalman. The Hankel matrix H[i, j] = h_{i+j+1} (i < K/2, j <= K/2, K Markov
   parameters, default 100) equals O Ctr, with
   O = [C; CA; ...] and Ctr = [B, AB, ...]. A rank-n SVD H ~ (U S^1/2)(S^1/2 V') gives both
   up to a similarity: C is the first row of O, B the first column of Ctr, and A solves
   O[:-1] A = O[1:] by least squares.

Where this differs from the appendix, and why. The appendix applies Ho-Kalman to the
observer's Markov parameters (with a Hankel matrix zero-padded on the assumption
C Atilde^p ~ 0). With noise-free z, as on the true-z cells, an ARX of order 10 over-fits a
4-state plant: the least-squares solution is not unique, the observer it picks need not be of
order 4, and on generated data that route put the identified poles 0.4 away from the true
ones (measured). Every exact ARX solution has the same input-output map, so the plant's
Markov parameters are unique and their Hankel matrix has rank 4; Ho-Kalman on them is exact
on noise-free data and is the standard OKID/ERA route on noisy data.

Horizon. An ARX of order 10 on 4 states carries 6 extra poles that nearly cancel with its
zeros; on the sim's data they sit at |q| ~ 0.9, so in a 20-parameter Hankel matrix they weigh
as much as the plant's own modes (identified poles off by 0.2, measured on l0 = 1.0 bags).
With K = 100 parameters they have decayed (0.9^50 ~ 0.005) while the plant's unstable and
integrating modes have not, and Ho-Kalman returns the ARX model's dominant poles.

Scaling. One step of force moves z by about 1e-5 m per N, so the fit runs on u / std(u) and
z / std(z) and B and C are scaled back afterwards (a change of units, not of the model).
"""
from __future__ import annotations

import numpy as np

from .linear_model import LinearModel
from .trajectories import Trajectory, total_samples

DEFAULT_P, DEFAULT_N = 10, 4  # paper Sec. 3.2
DEFAULT_MARKOV = 100  # Markov parameters in the Hankel matrix (see "Horizon")


def fit_arx(trajs: list[Trajectory], p: int = DEFAULT_P) -> tuple[np.ndarray, np.ndarray]:
    """ARX coefficients (g_z, g_u), each (p,): g[k-1] multiplies the value k steps back."""
    rows, targets = [], []
    for t in trajs:
        z, u = t.z, t.u
        for i in range(p, len(z)):
            past_u = u[i - p:i][::-1]
            if not np.isfinite(z[i]) or not np.all(np.isfinite(past_u)):
                continue
            rows.append(np.concatenate([z[i - p:i][::-1], past_u]))
            targets.append(z[i])
    if len(rows) < 2 * p:
        raise ValueError(f"ARX of order {p} needs at least {2 * p} regression rows "
                         f"(trajectories longer than p = {p}), got {len(rows)}")
    g, *_ = np.linalg.lstsq(np.array(rows), np.array(targets), rcond=None)
    return g[:p], g[p:]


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
    """(A, B, C) of order n from Markov parameters h_1, h_2, ... (rows x cols Hankel)."""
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


def _scales(trajs: list[Trajectory]) -> tuple[float, float]:
    z = np.concatenate([t.z for t in trajs])
    u = np.concatenate([t.u for t in trajs])
    return float(np.nanstd(z)) or 1.0, float(np.nanstd(u)) or 1.0


def fit(trajs: list[Trajectory], p: int = DEFAULT_P, n: int = DEFAULT_N, dt_s: float = 0.02,
        markov: int = DEFAULT_MARKOV) -> LinearModel:
    sz, su = _scales(trajs)
    scaled = [Trajectory(t.state, t.z / sz, t.u / su) for t in trajs]
    g_z, g_u = fit_arx(scaled, p)
    h = plant_markov(g_z, g_u, markov)
    A, B, C, S = ho_kalman(h, n, rows=markov // 2)
    return LinearModel(A, B / su, C * sz, dt_s, "arxhk",
                       {"p": p, "n": n, "markov_parameters": markov, "samples": total_samples(trajs), "trajectories": len(trajs),
                        "hankel_singular_values": S[:n + 2].tolist(), "z_scale_m": sz, "u_scale_n": su})
