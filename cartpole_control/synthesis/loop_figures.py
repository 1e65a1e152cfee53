"""The figures of a closed loop u = K (z + n) around a plant P (force -> z), for any linear
controller: an H-infinity controller, or SAC's local linearization (sac/linearization.py).

Conventions of hinf_synthesis.closed_loop (positive feedback, u = K y):

    T = P K / (1 - P K)   (measurement noise n -> z; Theorem 1 bounds ||T||_inf from below),
    S = 1 / (1 - P K) = 1 + T   (output disturbance -> z),

and the loop gain of the usual negative-feedback form, L = -P K, for the margins. The plant has
an unstable pole, so the Nyquist reading of a single gain margin is ambiguous (the loop may lose
stability when the gain is lowered as well as raised). ``gain_margins`` therefore finds, by
bisection on the closed loop's eigenvalues, the range of scalings k of K that keep the loop
stable, and ``delay_margin`` the largest whole number of periods of extra delay (a z^-d in the
loop) it survives, both exactly on the discrete loop. The phase margin is python-control's
(``stability_margins``, at the gain crossing that gives the smallest margin).
"""
from __future__ import annotations

import math
import warnings

import control
import numpy as np

from cartpole_control.synthesis.hinf_synthesis import closed_loop, hinf_norm, is_stable
from cartpole_control.synthesis.limits import delayed  # z^-d K


def _stable(plant, K, scale: float = 1.0, periods: int = 0) -> bool:
    return is_stable(closed_loop(plant, delayed(K * scale, periods)))


def gain_margins(plant: control.StateSpace, K: control.StateSpace, max_db: float = 60.0,
                 tol_db: float = 0.05) -> tuple[float, float]:
    """(down, up) [dB]: K scaled by any k with -down < 20 log10 k < up keeps the loop stable
    (each capped at max_db); (0, 0) if the loop is unstable."""
    if not _stable(plant, K):
        return 0.0, 0.0

    def edge(sign: float) -> float:
        lo, hi = 0.0, max_db
        if _stable(plant, K, 10 ** (sign * hi / 20)):
            return max_db
        while hi - lo > tol_db:
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if _stable(plant, K, 10 ** (sign * mid / 20)) else (lo, mid)
        return lo

    return edge(-1.0), edge(+1.0)


def delay_margin(plant: control.StateSpace, K: control.StateSpace, max_periods: int = 20) -> int:
    """The largest d <= max_periods such that the loop with d extra periods of delay is stable
    (-1 if it is unstable without delay)."""
    if not _stable(plant, K):
        return -1
    for d in range(1, max_periods + 1):
        if not _stable(plant, K, periods=d):
            return d - 1
    return max_periods


def phase_margin_deg(plant: control.StateSpace, K: control.StateSpace) -> float:
    """python-control's phase margin of L = -P K [deg] (inf without a gain crossing). Its
    polynomial method warns and falls back to the frequency response on high-order loops (a
    200-tap SAC controller): the fallback is what is wanted, so the warning is silenced."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="stability_margins: Falling back")
        _, pm, *_ = control.stability_margins(-control.series(K, plant))
    return float(pm)


def loop_figures(plant: control.StateSpace, K: control.StateSpace) -> dict:
    """stable, t_inf, s_inf, gain_margin_db (the smaller of down and up), gain_down_db,
    gain_up_db, phase_margin_deg, delay_margin_periods; norms inf where unstable."""
    T = closed_loop(plant, K)
    stable = is_stable(T)
    S = control.ss(T.A, T.B, T.C, np.asarray(T.D) + 1.0, T.dt)
    down, up = gain_margins(plant, K)
    pm = phase_margin_deg(plant, K) if stable else float("nan")
    return {"stable": stable, "t_inf": hinf_norm(T) if stable else math.inf,
            "s_inf": hinf_norm(S) if stable else math.inf,
            "gain_margin_db": min(down, up), "gain_down_db": down, "gain_up_db": up,
            "phase_margin_deg": pm, "delay_margin_periods": delay_margin(plant, K)}
