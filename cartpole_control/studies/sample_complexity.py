"""Fig. 4 of the paper: the maximum stabilized angle against the identification budget.

Per fixation and identification method (ARXHK, the paper's; N4SID beside it), `datasets`
random datasets at each budget of BUDGETS samples (Appendix E), each a cached design
(design_rows); the plot draws the median and quartiles, one panel per data sensor.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.sysid.cell_data import CellData
from cartpole_control.studies.design_rows import DesignSpec, design_row
from cartpole_sim.result_store import ResultStore

BUDGETS = (100, 1000, 5000, 10000, 15000, 20000)  # Appendix E
FIG4_METHODS = ("arxhk", "n4sid")


@dataclass(frozen=True)
class Fig4Grid:
    """The designs of a Fig. 4 panel: every identification budget [samples] x method x dataset
    seed (0 .. datasets - 1), each angle found in `iterations` bisection steps."""

    budgets: Sequence[int] = BUDGETS
    methods: Sequence[str] = ("arxhk", "n4sid")
    datasets: int = 7
    iterations: int = 10


def fig4_rows(cache: ResultStore, cell: CellData, fixation_m: float, sensor: str, grid: Fig4Grid, epsilon: float,
              nu: float, params: CartpoleParams = CartpoleParams(),
              progress: Callable[[int], object] = lambda n: None) -> list[dict]:
    """The designs of one panel's fixation: every budget of `grid` the cell holds, method and
    dataset, identified on and tested with `sensor`. progress(n) is told of n designs done (or
    skipped)."""
    budgets, methods, datasets, iterations = grid.budgets, grid.methods, grid.datasets, grid.iterations
    rows = []
    for b in budgets:
        if b > cell.samples:
            progress(datasets * len(methods))
            continue
        for m in methods:
            for k in range(datasets):
                spec = DesignSpec(m, fixation_m, b, k, epsilon, (sensor,), sensor, iterations, nu=nu, params=params)
                rows.append(dict(design_row(cache, cell, spec), fig4=True))
                progress(1)
    return rows


def fig4_points(rows: Sequence[dict], sensor: str, fixation_m: float, method: str) -> dict[int, list[float]]:
    """{samples: [angle per dataset]} of one curve."""
    pts: dict[int, list[float]] = {}
    for r in rows:
        if (r["data_sensor"] == sensor and r["fixation"] == fixation_m and r["method"] == method and r.get("fig4")
                and sensor in r["angles"]):
            pts.setdefault(r["samples"], []).append(r["angles"][sensor])
    return pts


METHOD_STYLES: Mapping[str, tuple[str, str]] = {"arxhk": ("-", "o"), "n4sid": ("--", "s")}  # line, marker


def plot_quartiles(ax, pts: Mapping[int, Sequence[float]], method: str, color: str, label: str,
                   alpha: float = 0.15) -> None:
    """One Fig. 4 curve on `ax`: the median over datasets against the budget, and the band of
    the 25th to 75th percentiles; `pts` is {samples: [value per dataset]}."""
    xs = sorted(pts)
    q = np.array([np.percentile(pts[x], [25, 50, 75]) for x in xs])
    ls, mk = METHOD_STYLES[method]
    ax.plot(xs, q[:, 1], ls, marker=mk, color=color, label=label)
    ax.fill_between(xs, q[:, 0], q[:, 2], color=color, alpha=alpha)


def plot_fig4(rows: Sequence[dict], fixations: Sequence[float], sensors: Sequence[str],
              methods: Sequence[str], path: str) -> None:
    """Median and quartiles per (fixation, method), one panel per sensor, saved as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(sensors), figsize=(4.2 * len(sensors), 3.4), squeeze=False)
    for ax, s in zip(axes[0], sensors):
        for i, f in enumerate(fixations):
            for m in methods:
                pts = fig4_points(rows, s, f, m)
                if pts:
                    plot_quartiles(ax, pts, m, f"C{i}", f"{m}, l0 = {f:.1f}")
        ax.set_xscale("log")
        ax.set_xlabel("identification samples")
        ax.set_ylabel("max stabilized angle [deg]")
        ax.set_title(f"H-inf on identified model, {s}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
