"""The paper as it was run: the uniform-rod pole beside the point mass, against the paper's Tab. 1.

The paper's theory (Theorem 1) is for a point mass on a massless pole; its PyBullet ran a
uniform rod (no URDF_USE_INERTIA_FROM_FILE), whose force-to-z zeros stay on the unit circle at
l0 >= 2/3, so the Theorem 1 bound of its simulated plant is 1 at every fixation of Tab. 1
(ZOH; cartpole_control/synthesis/limits.py). This module joins the two plants' sweeps (each cell 100
episodes through the graph, cartpole_sim/experiments/sweep.py) with the paper's numbers and the bound:

  ``comparison_rows``  one row per (sensor, controller, l0): the paper's, the rod's and the
                       point mass's mean reward and success rate; the bound of each plant and
                       the shipped H-infinity controller's ||T||inf on each;
  ``plant_trends``     the paper's three trends, per plant and controller (sweep_report.trends);
  ``write_report``     OUT/plants.json, plants.md and plants.png (mean reward against l0, one
                       line per plant and controller, the paper's dashed, a panel per sensor).
"""
from __future__ import annotations

import json
import os

from cartpole_sim.cells import DEFAULT_POLE_MODEL, PLANT_LABEL, SENSORS
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.paper import paper_tab1
from cartpole_sim.experiments.sweep_report import trends

from cartpole_control.synthesis.limits import poles_and_zeros, theorem1_bound

PLANTS = ("uniform_rod", "point_mass")
CONTROLLERS = ("hinf", "sac")


def load_cells(*results_paths: str) -> list[dict]:
    """The pooled cells of sweep results.json files (sweep_report.aggregate), every cell naming
    its pole model; FileNotFoundError naming the sweep that makes a missing file."""
    cells = []
    for path in results_paths:
        if not os.path.exists(path):
            raise FileNotFoundError(f"no sweep results at {path}: run scripts/sweep.py with --out "
                                    f"{os.path.dirname(path)} (see scripts/plants_report.py --help)")
        with open(path) as f:
            cells += [{**c, "pole_model": c.get("pole_model", DEFAULT_POLE_MODEL)} for c in json.load(f)]
    return cells


def bound(fixation_m: float, pole_model: str, discretization: str = "zoh") -> float:
    """Theorem 1's lower bound on ||T||inf for the plant (limits.py)."""
    return theorem1_bound(*poles_and_zeros(fixation_m, CartpoleParams(pole_model=pole_model), discretization))


def comparison_rows(cells: list[dict]) -> list[dict]:
    """One row per (sensor, controller, l0) that either plant's sweep holds, in Tab. 1's order."""
    paper = paper_tab1()
    index = {(c["sensor"], c["controller"], c["fixation"], c["pole_model"]): c for c in cells}
    keys = sorted({k[:3] for k in index}, key=lambda k: (SENSORS.index(k[0]), CONTROLLERS.index(k[1]), -k[2]))
    rows = []
    for s, c, f in keys:
        row = {"sensor": s, "controller": c, "fixation": f}
        if (f, s, c) in paper:
            row["paper"] = {"mean_reward": paper[(f, s, c)][0], "success_rate": paper[(f, s, c)][1]}
        for pm in PLANTS:
            x = index.get((s, c, f, pm))
            entry = {"bound_zoh": bound(f, pm), "bound_euler": bound(f, pm, "euler")}
            if x is not None:
                entry.update({k: x[k] for k in ("mean_reward", "stderr", "success_rate", "episodes")})
                if "hinf_T" in x:
                    entry.update({"hinf_T": x["hinf_T"], "hinf_method": x["hinf_method"]})
            row[pm] = entry
        rows.append(row)
    return rows


def perception_error_by_plant(fixations, sensor: str = "depth", episodes: int = 5) -> list[dict]:
    """The CNN's error [mm] along closed-loop episodes on each plant: the shipped true-z SAC
    policy of that plant balances on the exact z while every frame is rendered and estimated
    (cartpole_perception/evaluation.closed_loop_errors), so both plants are seen along their
    own balancing trajectories. Shows whether one CNN per l0 serves both plants."""
    import numpy as np
    import torch

    from cartpole_perception.estimator import FixationEstimator
    from cartpole_perception.evaluation import closed_loop_errors

    from cartpole_control.studies.shipped_controllers import shipped_controller

    torch.set_num_threads(1)
    rows = []
    for f in fixations:
        est = FixationEstimator(sensor, f)
        for pm in PLANTS:
            runs = closed_loop_errors(est, shipped_controller("sac", "true", f, pm), episodes,
                                      params=CartpoleParams(pole_model=pm))
            err = np.concatenate([r["z_hat"] - r["z"] for r in runs]) * 1e3
            rows.append({"sensor": sensor, "fixation": float(f), "pole_model": pm, "frames": int(err.size),
                         "rmse_mm": float(np.sqrt(np.mean(err**2))), "max_abs_mm": float(np.max(np.abs(err)))})
    return rows


def plant_trends(cells: list[dict]) -> list[dict]:
    """The paper's trends checked on each plant's cells (each trend names its pole_model)."""
    return trends(cells)


def _fmt(entry: dict | None) -> str:
    if not entry or "mean_reward" not in entry:
        return "-"
    return f"{entry['mean_reward']:.1f} ± {entry['stderr']:.1f} ({entry['success_rate']:.2f})"


def markdown(rows: list[dict], checks: list[dict], sources: dict, perception: list[dict] | None = None) -> str:
    lines = ["# The paper as it was run: uniform rod beside point mass", "",
             "Mean reward ± standard error (success rate), 100 episodes a cell through the graph. "
             "The paper's PyBullet simulated the uniform rod; its theory is for the point mass. "
             "Bound: Theorem 1's lower bound on ||T||inf for the exact (ZOH) plant; ||T||inf: the "
             "shipped H-infinity controller's, with that plant's true linearization.", "",
             "Sources: " + ", ".join(f"{PLANT_LABEL[k]} `{v}`" for k, v in sources.items()), "",
             "| observation | controller | l0 | paper | uniform rod | point mass | bound rod / point mass "
             "| ‖T‖∞ rod / point mass |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = r.get("paper")
        paper = f"{p['mean_reward']:.1f} ({p['success_rate']:.2f})" if p else "-"
        rod, pm = r["uniform_rod"], r["point_mass"]
        norms = (f"{rod.get('hinf_T', float('nan')):.2f} / {pm.get('hinf_T', float('nan')):.2f}"
                 if r["controller"] == "hinf" else "")  # nan: that plant's sweep lacks the cell
        lines.append(f"| {r['sensor']} | {r['controller']} | {r['fixation']:.1f} | {paper} | {_fmt(rod)} | "
                     f"{_fmt(pm)} | {rod['bound_zoh']:.3f} / {pm['bound_zoh']:.3f} | {norms} |")
    lines += ["", "The rod's forward-Euler bound (the paper's discretization) is "
              + ", ".join(f"{r['uniform_rod']['bound_euler']:.3f} at l0 = {r['fixation']:.1f}"
                          for r in rows if r["sensor"] == rows[0]["sensor"] and r["controller"] == rows[0]["controller"])
              + ": Euler moves the rod's unit-circle zeros just outside it; the exact plant's bound is 1.",
              "", "## Trends (paper Sec. 5), per plant", ""]
    for t in checks:
        state = "held" if t["held"] else "did not hold"
        extra = f" ({'; '.join(t['exceptions'])})" if t["exceptions"] else ""
        lines.append(f"- {PLANT_LABEL[t['pole_model']]}, {t['controller']}: {t['trend']}: **{state}** "
                     f"over {t['checked']} comparisons{extra}")
    if perception:
        lines += ["", "## One CNN for both plants", "",
                  "The rod and the point mass look the same to the camera (only the pole's inertia "
                  "differs), so each l0 has one CNN. Its error along balancing episodes of each plant "
                  f"(frames a cell in the table; the plant's own true-z SAC policy acting, seed 987654):", "",
                  "| sensor | l0 | plant | frames | RMSE [mm] | max abs [mm] |", "|---|---|---|---|---|---|"]
        lines += [f"| {p['sensor']} | {p['fixation']:.1f} | {PLANT_LABEL[p['pole_model']]} | {p['frames']} | "
                  f"{p['rmse_mm']:.2f} | {p['max_abs_mm']:.2f} |" for p in perception]
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sensors = [s for s in SENSORS if any(r["sensor"] == s for r in rows)]
    fig, axes = plt.subplots(1, len(sensors), figsize=(5 * len(sensors), 3.8), squeeze=False, sharey=True)
    colors = {"hinf": "tab:red", "sac": "tab:blue"}
    styles = {"uniform_rod": "-o", "point_mass": "-s"}
    for ax, s in zip(axes[0], sensors):
        for c in CONTROLLERS:
            rs = sorted((r for r in rows if r["sensor"] == s and r["controller"] == c), key=lambda r: r["fixation"])
            if not rs:
                continue
            for pm in PLANTS:
                pts = [(r["fixation"], r[pm]) for r in rs if "mean_reward" in r[pm]]
                if pts:
                    ax.errorbar([f for f, _ in pts], [e["mean_reward"] for _, e in pts],
                                yerr=[e["stderr"] for _, e in pts], fmt=styles[pm], color=colors[c], capsize=2,
                                mfc="none" if pm == "uniform_rod" else None, label=f"{c}, {PLANT_LABEL[pm]}")
            paper = [(r["fixation"], r["paper"]["mean_reward"]) for r in rs if "paper" in r]
            if paper:
                ax.plot(*zip(*paper), ":^", color=colors[c], alpha=0.6, label=f"{c}, paper")
        ax.set_title(f"{s} z")
        ax.set_xlabel("fixation height l0 [m]")
        ax.invert_xaxis()
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("mean reward (steps survived)")
    axes[0][0].legend(fontsize=7)
    fig.suptitle("Mean reward against l0: the paper, the uniform rod it simulated, the point mass of its theory")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(out_dir: str, point_mass_results: str, rod_results: str,
                 perception: list[dict] | None = None) -> dict:
    """Write OUT/plants.json, plants.md, plants.png from the two sweeps' results.json, with the
    rows of perception_error_by_plant if given (else those of an earlier plants.json)."""
    cells = load_cells(point_mass_results, rod_results)
    if not any(c["pole_model"] == "uniform_rod" for c in cells):
        raise FileNotFoundError(f"{rod_results} holds no uniform-rod cell: run the rod sweep "
                                f"(scripts/sweep.py --pole-models uniform_rod)")
    rod_keys = {(c["sensor"], c["controller"], c["fixation"]) for c in cells if c["pole_model"] == "uniform_rod"}
    cells = [c for c in cells if (c["sensor"], c["controller"], c["fixation"]) in rod_keys]  # like for like
    rows = comparison_rows(cells)
    checks = plant_trends(cells)
    sources = {"point_mass": point_mass_results, "uniform_rod": rod_results}
    previous = os.path.join(out_dir, "plants.json")
    if perception is None and os.path.exists(previous):
        with open(previous) as f:
            perception = json.load(f).get("perception")
    os.makedirs(out_dir, exist_ok=True)
    with open(previous, "w") as f:
        json.dump({"rows": rows, "trends": checks, "sources": sources, "perception": perception}, f, indent=1)
    with open(os.path.join(out_dir, "plants.md"), "w") as f:
        f.write(markdown(rows, checks, sources, perception))
    plot(rows, os.path.join(out_dir, "plants.png"))
    return {"rows": rows, "trends": checks}
