"""Fig. 4 by the paper's protocol (issue 31, item 4): reward and maximum stabilized angle against
the identification budget, ARXHK beside N4SID, for every observation.

Per cell (sensor, l0), budget of BUDGETS samples (Appendix E) and method, seven random
datasets of the cell's own perceived z (paper_protocol.dataset_trajectories: whole
trajectories in the order of the dataset's seed), each identified (ARXHK by the `orders`
pipeline: the OKID route with the ARX order the protocol chose per observation at l0 = 1.0,
read from reports/control/paper_protocol.json; N4SID as shipped), closed by the H-infinity
controller of the paper's weights (Appendix E epsilon, nu = 1), and evaluated in-process with
the cell's real renderer and CNN (never a noise model): mean reward over TRIALS episodes from
the sim's initial-state distribution (seed design.EVAL_SEED) and the maximum stabilized angle
(bisection from rest). A design the method cannot make (too few samples for its order) or
that has no stabilizing controller scores 0 in both. Cached by code, data and CNN weights.

The figure draws, per observation, the median and the 25th/75th quartile band of the seven
datasets against the budget, one line per (l0, method); ``fig4_targets`` checks the issue's
target: the ARXHK median reward positive by 1,000 samples and within 10% of its
20,000-sample value by 5,000 samples.
"""
from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from cartpole_sim.cells import SENSORS
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.result_store import REPO_ROOT

from cartpole_control.sysid.cell_data import SYSID_ROOT, CellData, load_cell, require_cells
from cartpole_control.synthesis.design import EVAL_SEED, design, max_angle, score
from cartpole_control.studies.design_rows import DESIGN_ROW_SOURCES, perception_digest
from cartpole_sim.experiments.paper_protocol import DATASETS, dataset_trajectories, paper_weights
from cartpole_control.studies.result_cache import ResultCache, cache_key, combine, source_digest
from cartpole_control.studies.sample_complexity import plot_quartiles
from cartpole_control.sysid import arxhk, n4sid

BUDGETS = (100, 1000, 5000, 10000, 15000, 20000)  # Appendix E
METHODS = ("arxhk", "n4sid")
TRIALS = 20  # episodes a point (issue 31: 20 trials are enough for the curves)
FIG4_SOURCES = DESIGN_ROW_SOURCES + ("cartpole_sim/experiments/paper_fig4.py", "cartpole_sim/experiments/paper_protocol.py")


def protocol_orders(path: str = os.path.join(REPO_ROOT, "reports", "control", "paper_protocol.json")) -> dict:
    """{sensor: p} the paper protocol chose at l0 = 1.0 (scripts/paper_protocol.py)."""
    with open(path) as fh:
        orders = json.load(fh).get("orders") or {}
    if not orders:
        raise FileNotFoundError(f"{path} names no ARX orders: run python scripts/paper_protocol.py first")
    return orders


def fig4_point(cache: ResultCache, cell: CellData, sensor: str, fixation_m: float, method: str, samples: int,
               dataset: int, order: int, params: CartpoleParams = CartpoleParams(), trials: int = TRIALS) -> dict:
    """One (cell, method, budget, dataset): stable with the true linearization, mean reward over
    `trials` episodes and max stabilized angle [deg], both 0 without a stabilizing design."""
    eps, nu = paper_weights(sensor)
    fit = {"p": int(order)} if method == "arxhk" else {}
    key = cache_key(f"paper_fig4|{params.pole_model}|{sensor}|{fixation_m:.2f}|{method}|{sorted(fit.items())}"
                    f"|{samples}|{dataset}|eps{eps:g}|nu{nu:g}|trials{trials}",
                    source_digest(FIG4_SOURCES), combine(cell.digest, *perception_digest([sensor], fixation_m)))
    row = cache.get(key)
    if row is not None:
        return row
    row = {"key": key, "sensor": sensor, "fixation": fixation_m, "pole_model": params.pole_model, "method": method,
           "fit": fit, "samples": samples, "dataset": dataset, "epsilon": eps, "noise_weight": nu}
    try:
        data = dataset_trajectories(cell, dataset, samples)
        model = arxhk.fit(data, **fit) if method == "arxhk" else n4sid.fit(data)
        d, rec = design(model, eps, fixation_m, params, noise_weight=nu)
    except (ValueError, RuntimeError, np.linalg.LinAlgError) as e:  # too few samples; no controller
        return cache.put({**row, "stable": False, "reward": 0.0, "angle_deg": 0.0, "error": str(e)[:200]})
    if not rec["stable_with_true"]:
        return cache.put({**row, "stable": False, "reward": 0.0, "angle_deg": 0.0})
    reward = score(d.K, fixation_m, sensor, trials, seed=EVAL_SEED, params=params)["mean_reward"]
    return cache.put({**row, "stable": True, "reward": float(reward),
                      "angle_deg": float(max_angle(d.K, fixation_m, sensor, params=params))})


def curves(rows: Sequence[dict], sensor: str, fixation_m: float, method: str, field: str) -> dict[int, list[float]]:
    """{budget: [field of each dataset]} of one curve."""
    out: dict[int, list[float]] = {}
    for r in rows:
        if (r["sensor"], r["fixation"], r["method"]) == (sensor, fixation_m, method):
            out.setdefault(r["samples"], []).append(r[field])
    return dict(sorted(out.items()))


def fig4_targets(rows: Sequence[dict], cells: Sequence[tuple[str, float]]) -> list[dict]:
    """Per cell: the ARXHK median reward at 1,000, 5,000 and 20,000 samples, and whether it is
    positive by 1,000 and within 10% of the 20,000-sample value by 5,000 (issue 31)."""
    out = []
    for s, f in cells:
        med = {b: float(np.median(v)) for b, v in curves(rows, s, f, "arxhk", "reward").items()}
        if not {1000, 5000, 20000} <= set(med):
            continue
        positive = med[1000] > 0
        near = med[20000] > 0 and abs(med[5000] - med[20000]) <= 0.1 * med[20000]
        out.append({"sensor": s, "l0": f, "median_reward": med, "positive_by_1000": positive,
                    "within_10pct_by_5000": near, "held": positive and near})
    return out


def plot_fig4(rows: Sequence[dict], sensors: Sequence[str], fixations: Sequence[float], path: str) -> None:
    """Median and quartile band of reward (top) and angle (bottom) against the budget, one
    column per observation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(sensors), figsize=(4.2 * len(sensors), 6.4), squeeze=False)
    for j, s in enumerate(sensors):
        for i, f in enumerate(fixations):
            for m in METHODS:
                for ax, field in zip(axes[:, j], ("reward", "angle_deg")):
                    pts = curves(rows, s, f, m, field)
                    if pts:
                        plot_quartiles(ax, pts, m, f"C{i}", f"{m}, l0 = {f:.1f}", alpha=0.12)
        for ax, name in zip(axes[:, j], ("mean reward (20 trials)", "max stabilized angle [deg]")):
            ax.set_xscale("log")
            ax.set_xlabel("identification samples")
            ax.set_ylabel(name)
            ax.set_title(f"H-inf on identified model, {s}")
        axes[0, j].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


@dataclass
class Fig4Plan:
    """What scripts/paper_fig4.py was asked for."""

    sensors: Sequence[str] = SENSORS
    fixations: Sequence[float] = (1.0, 0.9)
    budgets: Sequence[int] = BUDGETS
    datasets: int = DATASETS
    trials: int = TRIALS
    orders: dict | None = None  # {sensor: ARX order}; None: the paper protocol's report's
    out: str = os.path.join(REPO_ROOT, "reports", "control")
    cache: str = os.path.join(REPO_ROOT, "runs", "paper_protocol", "fig4.jsonl")
    command: str = "python scripts/paper_fig4.py"


def run_fig4(plan: Fig4Plan, progress=tqdm) -> list[dict]:
    """Every point (cached), then paper_fig4.{png,json,md} in plan.out."""
    cells = [(s, f) for s in plan.sensors for f in plan.fixations]
    require_cells(SYSID_ROOT, cells)
    orders, cache, rows = plan.orders or protocol_orders(), ResultCache(plan.cache), []
    jobs = [(s, f, m, b, k) for s, f in cells for m in METHODS for b in plan.budgets for k in range(plan.datasets)]
    data = {}
    for s, f, m, b, k in progress(jobs, desc="fig 4", unit="design"):
        if (s, f) not in data:
            data = {(s, f): load_cell(SYSID_ROOT, s, f)}
        rows.append(fig4_point(cache, data[(s, f)], s, f, m, b, k, orders[s], trials=plan.trials))
    targets = fig4_targets(rows, [c for c in cells if c[0] in ("true", "depth")])
    os.makedirs(plan.out, exist_ok=True)
    plot_fig4(rows, plan.sensors, plan.fixations, os.path.join(plan.out, "paper_fig4.png"))
    with open(os.path.join(plan.out, "paper_fig4.json"), "w") as fh:
        json.dump({"command": plan.command, "orders": orders, "targets": targets,
                   "rows": [{k: v for k, v in r.items() if k != "key"} for r in rows]}, fh, indent=1)
    with open(os.path.join(plan.out, "paper_fig4.md"), "w") as fh:
        fh.write(fig4_document(rows, targets, plan, orders))
    return rows


def fig4_document(rows: Sequence[dict], targets: Sequence[dict], plan: Fig4Plan, orders: dict) -> str:
    lines = ["# Fig. 4 by the paper's protocol", "",
             f"`{plan.command}` (cartpole_sim/experiments/paper_fig4.py). Per cell, budget and method: {plan.datasets} random "
             f"datasets of the cell's own perceived z; ARXHK by the paper protocol's `orders` pipeline (ARX order "
             f"{', '.join(f'{s} p = {p}' for s, p in orders.items())}, chosen at l0 = 1.0), N4SID as shipped; the "
             "paper's weights; reward over "
             f"{plan.trials} episodes and the max stabilized angle, in-process with the real renderer and CNN "
             "(0 for a design that is not stable with the true linearization). Median [25th, 75th percentile] "
             "over the datasets. Figure: paper_fig4.png.", "",
             "| sensor | l0 | method | " + " | ".join(f"{b:,}" for b in plan.budgets) + " |",
             "|---|---|---|" + "---|" * len(plan.budgets)]
    for s in plan.sensors:
        for f in plan.fixations:
            for m in METHODS:
                rw, an = curves(rows, s, f, m, "reward"), curves(rows, s, f, m, "angle_deg")
                cells = []
                for b in plan.budgets:
                    if b not in rw:
                        cells.append("-")
                        continue
                    q = np.percentile(rw[b], [25, 50, 75])
                    cells.append(f"{q[1]:.0f} [{q[0]:.0f}, {q[2]:.0f}], {np.median(an[b]):.2f} deg")
                lines.append(f"| {s} | {f:.1f} | {m} | " + " | ".join(cells) + " |")
    lines += ["", "Target (issue 31): the ARXHK median reward positive by 1,000 samples and within 10% of its "
              "20,000-sample value by 5,000, on true z and depth at l0 = 1.0 and 0.9.", ""]
    for t in targets:
        med = t["median_reward"]
        lines.append(f"- {t['sensor']} l0 = {t['l0']:.1f}: median {med[1000]:.0f} at 1,000, {med[5000]:.0f} at "
                     f"5,000, {med[20000]:.0f} at 20,000: **{'held' if t['held'] else 'missed'}**")
    return "\n".join(lines) + "\n"
