"""Balanced truncation of a discrete-time model that keeps its unstable modes exactly.

The stable/unstable split of Hsu and Hou (1991), which SLICOT's AB09MD implements: an ordered
real Schur form puts the modes with |lambda| >= `boundary` first, a Sylvester equation
decouples them from the rest, and only the stable part is reduced, by square-root balanced
truncation on its discrete Gramians. python-control 0.10.2's ``balred`` calls AB09MD with the
continuous-time stability boundary whatever the system's dt, so it cannot be used on a
discrete model with modes on the unit circle; hence this module.

Used by arxhk's "integrators" variant: its ARX polynomial has the cart's double integrator
(two poles at q = 1) as a factor, and reducing it to n = 4 must not move them.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

# |lambda| at or above this is kept: a double root at q = 1 computed in floating point splits by
# up to ~sqrt(machine epsilon) times the basis' condition (1e-6 seen), so not 1 exactly.
BOUNDARY = 0.999


def _psd_root(W: np.ndarray) -> np.ndarray:
    """R with R R' = W for a symmetric positive semi-definite W (negative rounding clipped)."""
    w, V = np.linalg.eigh((W + W.T) / 2)
    return V * np.sqrt(np.clip(w, 0.0, None))


def split_unstable(A: np.ndarray, B: np.ndarray, C: np.ndarray, boundary: float = BOUNDARY):
    """((A1, B1, C1), (A2, B2, C2)) with the same transfer function as (A, B, C) when summed:
    the modes with |lambda| >= boundary in the first, the others in the second."""
    T, Z, k = sla.schur(A, output="real", sort=lambda re, im: re * re + im * im >= boundary ** 2)
    Bt, Ct = Z.T @ B, C @ Z
    A11, A12, A22 = T[:k, :k], T[:k, k:], T[k:, k:]
    # x = [[I, X], [0, I]] xi block-diagonalizes T when A11 X - X A22 + A12 = 0
    X = sla.solve_sylvester(A11, -A22, -A12)
    return (A11, Bt[:k] - X @ Bt[k:], Ct[:, :k]), (A22, Bt[k:], Ct[:, k:] + Ct[:, :k] @ X)


def reduce_keeping_unstable(A: np.ndarray, B: np.ndarray, C: np.ndarray, n: int,
                            boundary: float = BOUNDARY) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, hsv) of order n: every mode with |lambda| >= boundary kept as it is, the stable
    part balanced-truncated to the rest; hsv are the stable part's Hankel singular values.
    ValueError if the unstable part alone has more than n states."""
    (A1, B1, C1), (A2, B2, C2) = split_unstable(A, B, C, boundary)
    k = A1.shape[0]
    if k > n:
        raise ValueError(f"the model has {k} modes with |lambda| >= {boundary}, more than the order {n}")
    Lc = _psd_root(sla.solve_discrete_lyapunov(A2, B2 @ B2.T))
    Lo = _psd_root(sla.solve_discrete_lyapunov(A2.T, C2.T @ C2))
    U, S, Vt = np.linalg.svd(Lo.T @ Lc)
    m = n - k
    if m == 0:
        return A1, B1, C1, S
    s = 1.0 / np.sqrt(S[:m])
    T, Ti = (Lc @ Vt[:m].T) * s, (s[:, None] * U[:, :m].T) @ Lo.T
    return (sla.block_diag(A1, Ti @ A2 @ T), np.vstack([B1, Ti @ B2]), np.hstack([C1, C2 @ T]), S)
