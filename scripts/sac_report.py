#!/usr/bin/env python3
"""Tables and learning curves of the SAC policies, from what train_sac.py wrote beside them.

Reads every cartpole_control/policies/sac_*.json (and its _episodes.csv), and the ablation
runs in reports/sac_ablation/ if present, and writes to --out (default reports/sac/):
  sac.md      one row per shipped cell: env steps, wall time, early stop, evaluation (20
              deterministic episodes, unseen seed), the paper's Tab. 1 RL numbers; then the
              ablation rows with the mean training reward per 5,000-step block
  curves.png  running mean (20 episodes) of the training reward against env steps per cell,
              as the paper's Fig. 5
Nothing is trained or evaluated here. With --json the last stdout line is the list of rows.

Example:
  python scripts/sac_report.py
"""
from __future__ import annotations

import argparse
import csv
import glob
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from cartpole_control.sac import POLICY_DIR  # noqa: E402
from cartpole_sim.paper import paper_tab1  # noqa: E402

BLOCK = 5000


def episodes(csv_path: str) -> tuple[np.ndarray, np.ndarray]:
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    return (np.array([int(r["env_steps"]) for r in rows]), np.array([float(r["reward"]) for r in rows]))


def block_means(steps: np.ndarray, rewards: np.ndarray, upto: int) -> list[float]:
    """Mean training reward of the episodes ending in each BLOCK-step block up to `upto`."""
    out = []
    for b in range(0, upto, BLOCK):
        m = (steps > b) & (steps <= b + BLOCK)
        out.append(round(float(rewards[m].mean()), 1) if m.any() else float("nan"))
    return out


def row_of(meta_path: str, paper: dict) -> dict:
    m = json.load(open(meta_path))
    steps, rewards = episodes(os.path.splitext(meta_path)[0] + "_episodes.csv")
    ev = m["evaluation"]
    return {"name": os.path.basename(os.path.splitext(meta_path)[0]), "sensor": m["sensor"], "fixation": m["fixation"],
            "env_steps": m["env_steps"], "episodes": m["episodes"], "wall_s": round(m["wall_s"], 1),
            "budget": m["budget"]["env_steps"], "stopped_early_at": (m["stopped_early"] or {}).get("at_steps"),
            "mean_reward": ev["mean_reward"], "success_rate": ev["success_rate"],
            "networks": m.get("networks"), "command": m["command"],
            "observation": m.get("observation", "z"), "pole_model": m.get("pole_model", "point_mass"),
            "paper": paper.get((float(m["fixation"]), m["sensor"], "sac")),
            "blocks": block_means(steps, rewards, min(m["env_steps"], 20_000)), "_curve": (steps, rewards)}


def plot(rows: list[dict], png: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), sharey=True)
    for ax, sensor in zip(axes, ("true", "depth", "rgb")):
        for r in sorted((r for r in rows if r["sensor"] == sensor), key=lambda r: -r["fixation"]):
            s, w = r["_curve"]
            if len(w) >= 20:
                ax.plot(s[19:], np.convolve(w, np.ones(20) / 20, mode="valid"), label=f"l0 = {r['fixation']}")
        ax.set_title(f"SAC, {sensor} z")
        ax.set_xlabel("env steps")
        ax.axhline(500, color="gray", lw=0.5)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("training reward (running mean of 20)")
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "sac"))
    ap.add_argument("--ablation-dir", default=os.path.join(ROOT, "reports", "sac_ablation"))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    paper = paper_tab1()
    shipped = [row_of(p, paper) for p in sorted(glob.glob(os.path.join(POLICY_DIR, "sac_*.json")))]
    if not shipped:
        print(f"no SAC policy metadata in {POLICY_DIR}: train with scripts/train_sac.py", file=sys.stderr)
        return 2
    ablation = [row_of(p, paper) for p in sorted(glob.glob(os.path.join(a.ablation_dir, "sac_*.json")))]
    os.makedirs(a.out, exist_ok=True)
    order = {"true": 0, "depth": 1, "rgb": 2}
    shipped.sort(key=lambda r: (order[r["sensor"]], -r["fixation"]))
    lines = ["# SAC policies (scripts/sac_report.py)", "",
             "Evaluation: 20 deterministic episodes in-process from seed 10,000 (never trained on).", "",
             "| sensor | l0 | env steps (budget) | wall s | stopped early at | mean reward | success | paper RL mean / success |",
             "|---|---|---|---|---|---|---|---|"]
    for r in shipped:
        p = r["paper"] or ("nan", "nan")
        lines.append(f"| {r['sensor']} | {r['fixation']} | {r['env_steps']:,} ({r['budget']:,}) | {r['wall_s']:.0f} | "
                     f"{r['stopped_early_at'] or '-'} | {r['mean_reward']:.1f} | {r['success_rate']:.2f} | "
                     f"{p[0]} / {p[1]} |")
    lines += ["", "Ablations (same script, seed 0, batch 64; one change at a time against the row it names). "
              f"blocks: mean training reward per {BLOCK:,}-step block, first 20,000 steps; observation: z = "
              "the z history alone (Appendix F), z+uK = and the last K forces the policy sent:", "",
              "| run | sensor, l0, pole | observation | actor input | critics read | budget | blocks | "
              "stopped early at | evaluation after the run |", "|---|---|---|---|---|---|---|---|---|"]
    runs, seen = [], set()
    for r in [s for s in shipped if s["sensor"] == "true"] + ablation:  # a shipped policy copied from its run once
        key = (r["command"], r["env_steps"], r["sensor"], r["fixation"])
        if key not in seen:
            seen.add(key)
            runs.append(r)
    for r in sorted(runs, key=lambda r: (order[r["sensor"]], -r["fixation"], r["pole_model"], r["name"])):
        n = r["networks"] or {}
        actor = "raw history / its spread" if "orders 0-0" in n.get("actor", "orders 0-0") else "difference basis"
        critics = "sim state" if n.get("critics", "").startswith("sim state") else "z history (as the actor)"
        lines.append(f"| {r['name']} | {r['sensor']}, {r['fixation']}, {r['pole_model']} | {r['observation']} | "
                     f"{actor} | {critics} | {r['budget']:,} | {' / '.join(f'{b:.0f}' for b in r['blocks'])} | "
                     f"{r['stopped_early_at'] or '-'} | {r['mean_reward']:.1f} at {r['env_steps']:,} steps |")
    with open(os.path.join(a.out, "sac.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    plot(shipped, os.path.join(a.out, "curves.png"))
    print("\n".join(lines))
    if a.json:
        print(json.dumps([{k: v for k, v in r.items() if k != "_curve"} for r in shipped + ablation]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
