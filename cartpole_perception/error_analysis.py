"""What a control design needs to know about a perception map's error e = z_hat - z [m].

Plain functions on numpy arrays: summary statistics on poses drawn over the training range,
the error's map over the pose (h, theta), and its character along a closed-loop trajectory
(autocorrelation and power spectrum), which tells whether the error is white (an output-noise
weight covers it) or slowly varying with the state (a bias the loop sees as a disturbance).
"""
from __future__ import annotations

import numpy as np


def error_stats(z_hat: np.ndarray, z: np.ndarray) -> dict:
    """Bias, RMSE, standard deviation, worst case and 99th percentile of |e|, in mm."""
    e = 1e3 * (np.asarray(z_hat, float) - np.asarray(z, float))
    return {"bias_mm": float(np.mean(e)), "rmse_mm": float(np.sqrt(np.mean(e ** 2))),
            "std_mm": float(np.std(e)), "max_abs_mm": float(np.max(np.abs(e))),
            "p99_abs_mm": float(np.percentile(np.abs(e), 99))}


def error_map(h: np.ndarray, theta: np.ndarray, e: np.ndarray, h_edges: np.ndarray,
              theta_edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean error and its RMS per (h, theta) bin: two (len(h_edges)-1, len(theta_edges)-1)
    arrays in the units of e, NaN where a bin is empty."""
    hi = np.clip(np.digitize(h, h_edges) - 1, 0, len(h_edges) - 2)
    ti = np.clip(np.digitize(theta, theta_edges) - 1, 0, len(theta_edges) - 2)
    shape = (len(h_edges) - 1, len(theta_edges) - 1)
    count, total, sq = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    np.add.at(count, (hi, ti), 1)
    np.add.at(total, (hi, ti), e)
    np.add.at(sq, (hi, ti), e ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan), np.where(count > 0, np.sqrt(sq / count), np.nan)


def autocorrelation(segments: list[np.ndarray], max_lag: int) -> np.ndarray:
    """Normalized autocorrelation rho[0..max_lag] of the error, pooled over segments (episodes):
    each segment has its own mean removed, products are summed over all segments at each lag.
    rho[0] = 1; for white noise |rho[k>0]| stays within about 2/sqrt(N)."""
    num, den = np.zeros(max_lag + 1), 0.0
    for s in segments:
        s = np.asarray(s, float) - np.mean(s)
        den += float(s @ s)
        for k in range(min(max_lag, len(s) - 1) + 1):
            num[k] += float(s[: len(s) - k] @ s[k:])
    return num / den if den > 0 else np.full(max_lag + 1, np.nan)


def power_spectrum(segments: list[np.ndarray], dt_s: float, nfft: int = 128) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectral density [units^2 / Hz] of the error by Welch's method (Hann,
    half overlap) over segments of at least nfft samples; (frequencies [Hz], psd)."""
    from scipy.signal import welch

    psds, weights = [], []
    for s in segments:
        if len(s) >= nfft:
            f, p = welch(np.asarray(s, float), fs=1.0 / dt_s, nperseg=nfft, detrend="constant")
            psds.append(p)
            weights.append(len(s))
    if not psds:
        return np.array([]), np.array([])
    return f, np.average(psds, axis=0, weights=weights)


def white_noise_fraction(rho: np.ndarray, n: int) -> float:
    """Share of lags 1..len(rho)-1 whose autocorrelation lies within the 95% band of white
    noise (+-1.96 / sqrt(n)): near 0.95 for white error, near 0 for slowly varying error."""
    band = 1.96 / np.sqrt(max(n, 1))
    return float(np.mean(np.abs(rho[1:]) <= band))
