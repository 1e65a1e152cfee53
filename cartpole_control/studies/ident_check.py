"""The identification check: identified poles and zeros beside the analytic ZOH ones.

Per fixation, each method's model on IDENT_SAMPLES samples of true-z data (dataset 0), and the
input/output methods (ARXHK, N4SID) on h + l0 theta computed from the recorded states, the
output without the sin of z = h + l0 sin(theta) (ident.md). Not cached: identification alone
takes seconds.
"""
from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from cartpole_sim.cells import METHODS
from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.synthesis.design import identify
from cartpole_control.synthesis.limits import poles_and_zeros
from cartpole_control.sysid.trajectories import Trajectory, total_samples

IDENT_SAMPLES = 20000
IO_METHODS = ("arxhk", "n4sid")  # the input/output methods: the full-state fit never sees z
IDENT_HEADER = ("| l0 | model | poles | zeros |", "|---|---|---|---|")


def roots(values: Iterable[complex]) -> str:
    """Roots sorted by real then imaginary part, 3 decimals ('+1.067', '+0.990+0.010j')."""
    out = []
    for r in sorted(np.asarray(list(values), complex), key=lambda c: (c.real, c.imag)):
        out.append(f"{r.real:+.3f}{r.imag:+.3f}j" if abs(r.imag) > 1e-6 else f"{r.real:+.3f}")
    return " ".join(out)


def ident_rows(trajs: list[Trajectory], fixation_m: float, params: CartpoleParams = CartpoleParams()) -> list[str]:
    """Markdown rows of one fixation: analytic (ZOH), each method, the I/O methods on h + l0 theta."""
    p, q = poles_and_zeros(fixation_m, params)
    budget = min(IDENT_SAMPLES, total_samples(trajs))
    rows = [f"| {fixation_m:.1f} | analytic (ZOH) | {roots(p)} | {roots(q)} |"]
    for m in METHODS:
        model = identify(trajs, m, fixation_m, budget, 0)
        rows.append(f"| {fixation_m:.1f} | {m} | {roots(model.poles())} | {roots(model.zeros())} |")
    linear = [Trajectory(t.state, t.state[:, 0] + fixation_m * t.state[:, 2], t.u) for t in trajs]
    for m in IO_METHODS:
        model = identify(linear, m, fixation_m, budget, 0)
        rows.append(f"| {fixation_m:.1f} | {m}, on h + l0 theta | {roots(model.poles())} | {roots(model.zeros())} |")
    return rows


def ident_document(rows: Iterable[str]) -> str:
    """ident.md: the header, what the rows are, and the rows."""
    return ("Poles and zeros of the identified models (20,000 samples of true-z data, dataset 0) "
            "beside the analytic ZOH linearization's; the 'on h + l0 theta' rows fit the output computed "
            "from the recorded states without the sin of z = h + l0 sin(theta).\n\n"
            + "\n".join([*IDENT_HEADER, *rows]) + "\n")
