"""N4SID subspace identification with CVA weighting, for many short trajectories.

The paper used MATLAB's n4sid with N4Weight = CVA and horizon 10 (Appendix B). This is our
own implementation of the same method (Van Overschee and De Moor, "N4SID", Automatica 1994;
their book, 1996, Sec. 4.3 and 6.1), written for what the cartpole data is: hundreds of
trajectories of 20 to 60 samples, which one long record (what libraries such as nfoursid
take) cannot represent without false transitions at the joins.

With horizon i, every window of 2i consecutive samples of a trajectory is one column of
the block Hankel matrices: past inputs and outputs W_p (rows 0..i-1), future inputs U_f and
outputs Y_f (rows i..2i-1), and the same with the past one row longer (W_p+: rows 0..i;
U_f-, Y_f-: rows i+1..2i-1). Then

    O_i = Y_f /_{U_f} W_p                    (oblique projection)
    W1 O_i Pi_perp(U_f) = U S V'            (CVA: W1 = (Y_f Pi_perp(U_f) Y_f' / J)^(-1/2))
    Gamma_i = W1^-1 U_n S_n^1/2              (extended observability matrix, order n)
    X_i = Gamma_i^+ O_i,  X_{i+1} = Gamma_{i-1}^+ O_{i+1}   (state sequences)

and (A, B) and C come from least squares on X_{i+1} = A X_i + B u_i, y_i = C X_i (D = 0: the
sampled plant is strictly causal). Trajectories shorter than 2i samples are not used.
"""
from __future__ import annotations

import numpy as np

from cartpole_sim.plant.model import CONTROL_PERIOD_S

from cartpole_control.sysid.linear_model import LinearModel
from cartpole_control.sysid.trajectories import Trajectory, total_samples

DEFAULT_HORIZON, DEFAULT_N = 10, 4


def _windows(trajs: list[Trajectory], length: int) -> tuple[np.ndarray, np.ndarray, int]:
    """(U, Y), each (length, J): every window of `length` samples of every trajectory."""
    us, ys, used = [], [], 0
    for t in trajs:
        ok = np.isfinite(t.z) & np.isfinite(t.u)
        n = len(ok) if ok.all() else int(np.argmin(ok))
        if n < length:
            continue
        used += n
        idx = np.arange(length)[:, None] + np.arange(n - length + 1)[None, :]
        us.append(t.u[idx])
        ys.append(t.z[idx])
    if not us:
        raise ValueError(f"N4SID with these settings needs trajectories of at least {length} samples")
    return np.concatenate(us, axis=1), np.concatenate(ys, axis=1), used


def _perp(M: np.ndarray, Uf: np.ndarray) -> np.ndarray:
    """M Pi_perp(U_f): the rows of M with their least-squares fit on the rows of U_f removed."""
    coef, *_ = np.linalg.lstsq(Uf.T, M.T, rcond=None)
    return M - (Uf.T @ coef).T


def _oblique(Yf: np.ndarray, Uf: np.ndarray, Wp: np.ndarray) -> np.ndarray:
    """Y_f /_{U_f} W_p = (Y_f Pi_perp W_p') (W_p Pi_perp W_p')^+ W_p."""
    Yp, Wpp = _perp(Yf, Uf), _perp(Wp, Uf)
    return (Yp @ Wpp.T) @ np.linalg.pinv(Wpp @ Wpp.T) @ Wp


def _inv_sqrt(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, V = np.linalg.eigh((S + S.T) / 2)
    w = np.maximum(w, 1e-12 * max(w.max(), 1e-300))
    return (V / np.sqrt(w)) @ V.T, (V * np.sqrt(w)) @ V.T


def fit(trajs: list[Trajectory], n: int = DEFAULT_N, horizon: int = DEFAULT_HORIZON,
        dt_s: float = CONTROL_PERIOD_S) -> LinearModel:
    i = horizon
    U, Y, used = _windows(trajs, 2 * i)
    J = U.shape[1]
    if J < 4 * i:
        raise ValueError(f"N4SID with horizon {i} needs at least {4 * i} windows, got {J}")
    Wp, Uf, Yf = np.vstack([U[:i], Y[:i]]), U[i:2 * i], Y[i:2 * i]
    Wp1, Uf1, Yf1 = np.vstack([U[:i + 1], Y[:i + 1]]), U[i + 1:2 * i], Y[i + 1:2 * i]
    Oi, Oi1 = _oblique(Yf, Uf, Wp), _oblique(Yf1, Uf1, Wp1)
    W1, W1_inv = _inv_sqrt(_perp(Yf, Uf) @ _perp(Yf, Uf).T / J)
    Us, S, _ = np.linalg.svd(W1 @ _perp(Oi, Uf), full_matrices=False)
    Gamma = W1_inv @ Us[:, :n] * np.sqrt(S[:n])  # (i, n)
    Xi = np.linalg.pinv(Gamma) @ Oi
    Xi1 = np.linalg.pinv(Gamma[:-1]) @ Oi1
    ui, yi = U[i:i + 1], Y[i:i + 1]
    AB, *_ = np.linalg.lstsq(np.vstack([Xi, ui]).T, Xi1.T, rcond=None)
    C, *_ = np.linalg.lstsq(Xi.T, yi.T, rcond=None)
    A, B = AB[:n].T, AB[n:].T
    return LinearModel(A, B, C.T, dt_s, "n4sid",
                       {"horizon": i, "n": n, "weighting": "CVA", "samples": total_samples(trajs),
                        "samples_used": int(used), "windows": int(J), "trajectories": len(trajs),
                        "singular_values": S[:2 * n].tolist()})
