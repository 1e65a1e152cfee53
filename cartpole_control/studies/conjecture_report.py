"""reports/conjecture/: the conjecture study's table, target check and figure (issue 35).

conjecture.json is {"command", "cells": [{"sensor", "l0", "controller", "samples",
"mean_reward", "success_rate", "roa_max_angle_deg", "roa_area", ...}]} with the rows of
studies/conjecture.py; conjecture.md states the target of the issue, checked on the rows, and
the table; conjecture.png draws reward and region of attraction against samples, one marker
per family and one colour per observation. Where realtime/ holds run_graph.py's JSON lines of
the new families in realtime mode (<controller>_<sensor>_l0_<l0>.json), the report tables them
against the issue's target: the 20 ms period held, no missed period over 10,000 steps.
"""
from __future__ import annotations

import glob
import json
import os

import numpy as np

MODEL_BASED = ("hinf", "mpc", "scheduled")
LABEL = {"hinf": "H-infinity (shipped)", "mpc": "MPC", "scheduled": "gain-scheduled LQ", "sac": "SAC (shipped)",
         "mpc_true_model": "MPC on the true-z model (ablation)"}
MARKER = {"hinf": "s", "mpc": "D", "scheduled": "v", "sac": "o", "mpc_true_model": "x"}
COLOUR = {"true": "tab:blue", "depth": "tab:orange", "rgb": "tab:green"}
TARGET_CELLS = (("rgb", 1.0), ("rgb", 0.8))
REWARD_TOLERANCE, SAMPLE_RATIO = 0.10, 0.25  # the target: within 10 %, a quarter of the samples


def _cell(rows: list[dict], sensor: str, l0: float) -> dict[str, dict]:
    return {r["controller"]: r for r in rows if r["sensor"] == sensor and abs(r["l0"] - l0) < 1e-9}


def target_check(rows: list[dict], budget_rows: list[dict] = ()) -> list[dict]:
    """Per target cell and model-based family (and each row of the samples axis): does it reach
    SAC's mean reward and region of attraction within 10 % with at most a quarter of SAC's
    samples, and which part misses."""
    out = []
    for sensor, l0 in TARGET_CELLS:
        cell = _cell(rows, sensor, l0)
        sac = cell.get("sac")
        fewer = [r for r in budget_rows if r["sensor"] == sensor and abs(r["l0"] - l0) < 1e-9
                 and r["controller"] in MODEL_BASED]  # SAC's snapshots are the other side of the axis
        for r in [cell.get(fam) for fam in MODEL_BASED] + fewer:
            if sac is None or r is None:
                continue
            fam = r["controller"]
            parts = {
                "reward_ok": r["mean_reward"] >= (1 - REWARD_TOLERANCE) * sac["mean_reward"],
                "roa_ok": r["roa_area"] >= (1 - REWARD_TOLERANCE) * sac["roa_area"],
                "samples_ok": r["samples"] <= SAMPLE_RATIO * sac["samples"],
            }
            out.append({"sensor": sensor, "l0": l0, "controller": fam, "budget": r.get("budget"),
                        "met": all(parts.values()), **parts,
                        "reward": r["mean_reward"], "sac_reward": sac["mean_reward"], "roa_area": r["roa_area"],
                        "sac_roa_area": sac["roa_area"], "samples": r["samples"], "sac_samples": sac["samples"]})
    return out


def _name(c: dict) -> str:
    if c.get("budget") is not None and c["controller"] == "sac":
        return f"SAC after {c['samples']:,} env steps"
    return LABEL[c["controller"]] + ("" if c.get("budget") is None else f" identified from {c['samples']:,} samples")


def _target_line(c: dict) -> str:
    miss = [k for k in ("reward", "roa", "samples") if not c[k + "_ok"]]
    return (f"- {c['sensor']} l0 = {c['l0']:.1f}, {_name(c)}: reward {c['reward']:.1f} against "
            f"SAC's {c['sac_reward']:.1f}, region of attraction {c['roa_area']:.2f} against {c['sac_roa_area']:.2f} "
            f"of the grid, {c['samples']:,} samples against {c['sac_samples']:,}: "
            + ("**met**" if c["met"] else f"**missed** ({', '.join(miss)})"))


def conclusion(rows: list[dict], budget_rows: list[dict] = ()) -> str:
    """Two sentences from the rows: the target's verdict, and each family's median region of
    attraction and samples over the cells measured."""
    checks = target_check(rows, budget_rows)
    met = [c for c in checks if c["met"]]
    if not checks:
        return "Not measured yet."
    if met:
        first = ("The conjecture holds here on RGB: " + "; ".join(
            f"{_name(c)} at l0 = {c['l0']:.1f} ({c['reward']:.1f} against SAC's {c['sac_reward']:.1f}, "
            f"{c['samples']:,} samples against {c['sac_samples']:,})" for c in met) + ".")
    else:
        names = {"reward": "mean reward", "roa": "region of attraction", "samples": "samples"}
        near = min(checks, key=lambda c: (sum(not c[k + "_ok"] for k in names), -c["reward"] / max(c["sac_reward"], 1)))
        missed = [names[k] for k in names if not near[k + "_ok"]]
        first = (f"No model-based controller meets the target on RGB at l0 = 1.0 and 0.8; the nearest, "
                 f"{_name(near)} at l0 = {near['l0']:.1f}, reaches {near['reward']:.1f} against SAC's "
                 f"{near['sac_reward']:.1f} and {near['roa_area']:.2f} of the grid against {near['sac_roa_area']:.2f} "
                 f"from {near['samples']:,} samples against {near['sac_samples']:,}, and misses on "
                 + " and ".join(missed) + ".")
    parts = []
    for fam in ("sac", "mpc", "scheduled", "hinf"):  # the ablation is not a family
        fam_rows = [r for r in rows if r["controller"] == fam]
        if fam_rows:
            parts.append(f"{LABEL[fam]} {np.median([r['roa_area'] for r in fam_rows]):.2f} of the grid from "
                         f"{int(np.median([r['samples'] for r in fam_rows])):,} samples")
    return first + " Over the cells measured, the median region of attraction is " + ", ".join(parts) + "."


def report_lines(rows: list[dict], command: str, budget_rows: list[dict] = ()) -> list[str]:
    grid = rows[0]["roa"] if rows else {"positions_m": [], "angles_deg": []}
    lines = ["# The paper's conjecture: region of attraction and data spent, per family", "",
             f"Written by `{command}` (cartpole_control/studies/conjecture.py). Every controller is the one the "
             "graph's node loads for the cell, measured in-process with the cell's renderer and CNN: the region of "
             f"attraction from rest on a grid of h0 in {grid['positions_m']} m and theta0 in "
             f"{grid['angles_deg'][0] if grid['angles_deg'] else '-'}..{grid['angles_deg'][-1] if grid['angles_deg'] else '-'} "
             "deg (a trial succeeds if it balances 500 steps; 'max angle' is the slice at h0 = 0 up to the first "
             "failing angle, 'area' the share of the grid that succeeds), the mean reward of episodes from the "
             "paper's random initial states (seed 12345, not a sweep's), and the environment samples the "
             "controller was made from (identification samples, or SAC's env steps).", "",
             "## Conclusion", "", conclusion(rows, budget_rows), "",
             "## Target (issue 35)", "",
             f"On RGB at l0 = 1.0 and 0.8, a model-based controller within {REWARD_TOLERANCE:.0%} of SAC's mean "
             f"reward and region of attraction with at most {SAMPLE_RATIO:.0%} of SAC's samples:", ""]
    checks = target_check(rows, budget_rows)
    lines += [_target_line(c) for c in checks] or ["- not measured yet"]
    if budget_rows:
        lines += ["", "## The samples axis", "",
                  "The model-based families identified again from fewer of the cell's own samples (the `orders` "
                  "pipeline, dataset 0), with the cell's shipped MPC weights held (studies/conjecture_budgets.py), "
                  "measured as above. SAC's rows, where there are any, are the policy snapshots of one training "
                  "run of the cell's shipped recipe (`train_sac.py --snapshot-every N`), their samples the env "
                  "steps trained; that run is a new draw of the recipe, not the shipped policy's own run, so "
                  "its last snapshot need not score as the shipped row does. The budgets draw from the bags this "
                  "run read; where those were recorded again, the row at the shipped controller's budget is "
                  "another identification than the shipped file's and need not equal its row.", "",
                  "| sensor | l0 | controller | samples | mean reward (se) | success | max angle [deg] | area |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in sorted(budget_rows, key=lambda r: (r["sensor"], -r["l0"], r["controller"], r["samples"])):
            name = "SAC (snapshot)" if r["controller"] == "sac" else LABEL[r["controller"]]
            lines.append(f"| {r['sensor']} | {r['l0']:.1f} | {name} | {r['samples']:,} | "
                         f"{r['mean_reward']:.1f} ({r['stderr']:.1f}) | {r['success_rate']:.2f} | "
                         f"{r['roa_max_angle_deg']:.0f} | {r['roa_area']:.2f} |")
    pairs = [(c["mpc"], c["mpc_true_model"]) for c in (_cell(rows, s, l0) for s, l0 in
                                                         sorted({(r["sensor"], r["l0"]) for r in rows}))
             if "mpc" in c and "mpc_true_model" in c]
    if pairs:
        lines += ["", "## Is the image cells' model the limit?", "",
                  "The cell's MPC (its model identified from the CNN's estimates) against the same weights and "
                  "filter on the model identified from true z at the same l0 (the ablation), both run on the "
                  "cell's CNN: if the true-z model does no better, the estimates' error in the loop, not the "
                  "model made from them, is what limits the cell.", "",
                  "| sensor | l0 | MPC, own model: reward / area | MPC, true-z model: reward / area |",
                  "|---|---|---|---|"]
        lines += [f"| {a['sensor']} | {a['l0']:.1f} | {a['mean_reward']:.1f} / {a['roa_area']:.2f} | "
                  f"{b['mean_reward']:.1f} / {b['roa_area']:.2f} |" for a, b in pairs]
    lines += ["", "## Every cell", "",
              "| plant | sensor | l0 | controller | samples | made from | mean reward (se) | success | "
              "max angle [deg] | area |", "|---|---|---|---|---|---|---|---|---|---|"]
    order = {"true": 0, "depth": 1, "rgb": 2}
    rank = {c: i for i, c in enumerate(LABEL)}
    for r in sorted(rows, key=lambda r: (r["plant"], order[r["sensor"]], -r["l0"], rank[r["controller"]])):
        lines.append(f"| {r['plant'].replace('_', ' ')} | {r['sensor']} | {r['l0']:.1f} | {LABEL[r['controller']]} | "
                     f"{r['samples']:,} | {r['data']} | {r['mean_reward']:.1f} ({r['stderr']:.1f}) | "
                     f"{r['success_rate']:.2f} | {r['roa_max_angle_deg']:.0f} | {r['roa_area']:.2f} |")
    lines += ["", "![reward and region of attraction against samples](conjecture.png)", ""]
    return lines


REALTIME_STEPS = 10_000  # the target: no missed period over this many realtime steps


def realtime_runs(directory: str) -> list[dict]:
    """run_graph.py's JSON lines in `directory` (<controller>_<sensor>_l0_<l0>.json, realtime mode),
    each with the controller its name gives and whether it meets the target."""
    out = []
    for path in sorted(glob.glob(os.path.join(directory, "*.json"))):
        controller, sensor, _, l0 = os.path.basename(path)[:-len(".json")].rsplit("_", 3)
        with open(path) as f:
            line = json.load(f)
        if line.get("mode") != "realtime":
            continue
        out.append({"controller": controller, "sensor": sensor, "l0": float(l0), "steps": line["steps"],
                    "missed_periods": line["missed_periods"], "late_commands": line["late_commands"],
                    "achieved_rate_hz": line["achieved_rate_hz"], "latency_ms": line["latency_ms"],
                    "step_lag_ms": line["step_lag_ms"], "scheduler": line["scheduler"],
                    "mean_reward": line["mean_reward"], "episodes": line["episodes"],
                    "met": line["steps"] >= REALTIME_STEPS and line["missed_periods"] == 0})
    return out


def realtime_lines(runs: list[dict]) -> list[str]:
    lines = ["", "## Realtime (issue 35's target: the 20 ms period, no missed period over "
             f"{REALTIME_STEPS:,} steps)", "",
             "`python scripts/run_graph.py --controller <c> --sensor <s> --fixation <l0> --mode realtime "
             "--rt-priority 50 --episodes 40 --seed 0`: the sim steps on a 50 Hz wall clock and holds the "
             "latest force; a missed period is a step taken over a period late, a late command a frame "
             "whose force did not arrive within its period. What else ran on the machine is in the "
             "closing notes, not here.", "",
             "| controller | sensor | l0 | scheduler | steps | missed periods | late commands | rate [Hz] | "
             "frame-to-force p50 / p99 / max [ms] | step lag p99 / max [ms] | target |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        lat, lag = r["latency_ms"], r["step_lag_ms"]
        lines.append(f"| {LABEL.get(r['controller'], r['controller'])} | {r['sensor']} | {r['l0']:.1f} | "
                     f"{r['scheduler']} | {r['steps']:,} | {r['missed_periods']} | {r['late_commands']} | "
                     f"{r['achieved_rate_hz']:.2f} | {lat['p50']:.2f} / {lat['p99']:.2f} / {lat['max']:.1f} | "
                     f"{lag['p99']:.2f} / {lag['max']:.1f} | {'met' if r['met'] else 'missed'} |")
    return lines


def figure(rows: list[dict], path: str, budget_rows: list[dict] = ()) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for r in rows:
        for ax, key in zip(axes, ("mean_reward", "roa_area")):
            ax.scatter(r["samples"], r[key], marker=MARKER[r["controller"]], color=COLOUR[r["sensor"]],
                       alpha=0.4 + 0.6 * (r["l0"] - 0.6) / 0.4,
                       **({} if MARKER[r["controller"]] == "x" else {"edgecolor": "k", "linewidth": 0.5}))
    for (sensor, l0, fam) in sorted({(r["sensor"], r["l0"], r["controller"]) for r in budget_rows}):
        xs = sorted((r for r in budget_rows if (r["sensor"], r["l0"], r["controller"]) == (sensor, l0, fam)),
                    key=lambda r: r["samples"])
        for ax, key in zip(axes, ("mean_reward", "roa_area")):
            ax.plot([r["samples"] for r in xs], [r[key] for r in xs], "-" + MARKER[fam], color=COLOUR[sensor],
                    alpha=0.4 + 0.6 * (l0 - 0.6) / 0.4, markersize=4, linewidth=1)
    for ax, label in zip(axes, ("mean reward (500: every episode balanced)", "region of attraction (share of grid)")):
        ax.set_xscale("log")
        ax.set_xlabel("environment samples the controller was made from")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], marker=MARKER[f], linestyle="", color="grey", label=LABEL[f]) for f in MARKER]
    handles += [plt.Line2D([], [], marker="o", linestyle="", color=c, label=s) for s, c in COLOUR.items()]
    axes[1].legend(handles=handles, fontsize=8, loc="best")
    fig.suptitle("Per cell: darker = higher l0 (1.0), lighter = lower (0.7); lines: the samples axis")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(rows: list[dict], out_dir: str, command: str, budget_rows: list[dict] = ()) -> None:
    os.makedirs(out_dir, exist_ok=True)
    realtime = realtime_runs(os.path.join(out_dir, "realtime"))
    keep = ("sensor", "l0", "plant", "controller", "file", "samples", "data", "mean_reward", "success_rate",
            "stderr", "episodes", "seed", "roa_max_angle_deg", "roa_area", "roa_area_m_deg", "roa")
    with open(os.path.join(out_dir, "conjecture.json"), "w") as f:
        json.dump({"command": command, "cells": [{k: r[k] for k in keep} for r in rows],
                   "samples_axis": [{k: v for k, v in r.items() if k != "roa"} for r in budget_rows],
                   "target": target_check(rows, budget_rows), "realtime": realtime}, f, indent=1)
    with open(os.path.join(out_dir, "conjecture.md"), "w") as f:
        f.write("\n".join(report_lines(rows, command, budget_rows) + (realtime_lines(realtime) if realtime else [])))
    if rows:
        figure(rows, os.path.join(out_dir, "conjecture.png"), budget_rows)

