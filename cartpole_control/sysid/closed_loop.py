"""A closed loop identified from data: the complementary sensitivity T from a probed run.

With a probe r added to the controller's force, u = K(z) + r and z = P u, so for a linear loop
(positive feedback, u = K y: hinf_synthesis.closed_loop's convention)

    u - r = K z = P K u = T r,   T = P K / (1 - P K),

whatever K is. ``fit_fir`` estimates T's impulse response h (``taps`` samples) by least squares
from the episodes of a bag: y = u - r against r, each episode from rest of the probe (zero
probe before its first frame); what the probe does not excite (the response to the initial
state, perception error) is noise uncorrelated with r. ``fir_hinf`` is ||T||inf of the FIR on
a frequency grid (the same grid as hinf_synthesis.hinf_norm). For a stable loop whose impulse
response has decayed within `taps` samples this is the loop's ||T||inf (issue 34's data check).
"""
from __future__ import annotations

import numpy as np


FIR_TAPS = 200  # the FIR length of the data check [steps]


def markov_parameters(A, B, C, D, taps: int = FIR_TAPS) -> np.ndarray:
    """h (taps,) of a discrete SISO system: h_0 = D, h_k = C A^(k-1) B: its impulse response,
    which fit_fir estimates from data (so fir_hinf of the first `taps` of them is what a
    `taps`-long FIR can at best report of the loop)."""
    A, B, C = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C))
    h = np.empty(taps)
    h[0] = float(np.asarray(D, float).reshape(-1)[0])
    x = B[:, 0]
    for k in range(1, taps):
        h[k] = float(C[0] @ x)
        x = A @ x
    return h


def lagged(r: np.ndarray, taps: int) -> np.ndarray:
    """The regressor matrix of one episode: row k holds r_k, r_(k-1), ..., r_(k-taps+1) (zeros
    before the episode's first sample)."""
    r = np.asarray(r, float)
    out = np.zeros((len(r), taps))
    for j in range(min(taps, len(r))):
        out[j:, j] = r[:len(r) - j]
    return out


def fit_fir(probes: list[np.ndarray], outputs: list[np.ndarray], taps: int = FIR_TAPS,
            skip: int = 0) -> np.ndarray:
    """h (taps,): the least-squares FIR from the probe to the output over all episodes (each a
    pair of equal-length arrays), leaving out each episode's first `skip` rows (the initial
    state's transient)."""
    rows, ys = [], []
    for r, y in zip(probes, outputs):
        r, y = np.asarray(r, float), np.asarray(y, float)
        if len(r) != len(y):
            raise ValueError(f"probe and output lengths differ: {len(r)} vs {len(y)}")
        ok = np.isfinite(y)
        X = lagged(r, taps)[skip:]
        rows.append(X[ok[skip:]])
        ys.append(y[skip:][ok[skip:]])
    X, y = np.vstack(rows), np.concatenate(ys)
    if len(y) < 4 * taps:
        raise ValueError(f"{len(y)} samples for {taps} taps: record more episodes")
    return np.linalg.lstsq(X, y, rcond=None)[0]


def fir_hinf(h: np.ndarray, points: int = 4000) -> float:
    """max over the unit circle of |sum_j h_j e^(-i w j)|, w log-spaced from 1e-5 to pi."""
    w = np.geomspace(1e-5, np.pi, points)
    return float(np.abs(np.exp(-1j * np.outer(w, np.arange(len(h)))) @ np.asarray(h, float)).max())
