"""The table and learning curves of the SAC policies, from what sac/training.py wrote beside them.

``write_report`` reads every ``sac_*.json`` of the policy directory (with its ``_episodes.csv``)
and of the ablation directory, and writes to the output directory:

  sac.md      one row per shipped policy (``shipped_table``): env steps and budget, wall time
              [s], early stop, evaluation (20 deterministic episodes, unseen seed), the paper's
              Tab. 1 RL numbers; then one row per distinct run (``ablation_table``: the true-z
              shipped ones and the ablations) with its mean training reward per 5,000-step block
  curves.png  running mean (20 episodes) of the training reward against env steps per shipped
              policy, one panel per sensor, as the paper's Fig. 5

Nothing is trained or evaluated here.
"""
from __future__ import annotations

import glob
import json
import os
import re

from cartpole_sim.cells import FIXATIONS, SENSORS, sac_file
from cartpole_sim.paper import paper_tab1
from cartpole_sim.plant.model import POLE_MODELS

from cartpole_control.sac import episode_log
from cartpole_control.sac.policy import POLICY_DIR

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REPORT_DIR = os.path.join(ROOT, "reports", "sac")
ABLATION_DIR = os.path.join(ROOT, "reports", "sac_ablation")
BLOCK = 5000  # env steps per block of the ablation table's training-reward means
BLOCKS_UPTO = 20_000  # the blocks cover the first 20,000 env steps
SENSOR_ORDER = {"true": 0, "depth": 1, "rgb": 2}


class MissingPolicies(FileNotFoundError):
    """No SAC policy metadata where the report looks for the shipped policies."""


def row_of(meta_path: str, paper: dict) -> dict:
    """One policy's row: its metadata's cell, budget, use (env_steps, episodes, wall_s [s]),
    early stop and evaluation, the paper's (mean reward, success) for the cell, the training
    reward per BLOCK steps and, under "_curve", its episode log (env steps, rewards)."""
    with open(meta_path) as f:
        m = json.load(f)
    steps, rewards = episode_log.read_log(os.path.splitext(meta_path)[0] + "_episodes.csv")
    ev = m["evaluation"]
    return {"name": os.path.basename(os.path.splitext(meta_path)[0]), "sensor": m["sensor"], "fixation": m["fixation"],
            "env_steps": m["env_steps"], "episodes": m["episodes"], "wall_s": round(m["wall_s"], 1),
            "budget": m["budget"]["env_steps"], "stopped_early_at": (m["stopped_early"] or {}).get("at_steps"),
            "mean_reward": ev["mean_reward"], "success_rate": ev["success_rate"],
            "networks": m.get("networks"), "command": m["command"],
            "observation": m.get("observation", "z"), "pole_model": m.get("pole_model", "point_mass"),
            "paper": paper.get((float(m["fixation"]), m["sensor"], "sac")),
            "blocks": episode_log.block_means(steps, rewards, min(m["env_steps"], BLOCKS_UPTO), BLOCK),
            "_curve": (steps, rewards)}


def shipped_names() -> set[str]:
    """The .json names of the shipped recipe's policies, every cell and plant (cells.sac_file)."""
    return {os.path.splitext(sac_file(s, f, pm))[0] + ".json" for s in SENSORS for f in FIXATIONS
            for pm in POLE_MODELS}


def rows_in(directory: str, paper: dict, names: set[str] | None = None) -> list[dict]:
    """row_of for every sac_*.json in `directory` (only those named in `names`, if given), by
    file name; never a run's selected policy (<policy>_bestK.json, train_sac.py --select-best:
    a checkpoint of the run beside it, which the SAC protocol report tables)."""
    return [row_of(p, paper) for p in sorted(glob.glob(os.path.join(directory, "sac_*.json")))
            if not re.search(r"_best\d+\.json$", p) and (names is None or os.path.basename(p) in names)]


def shipped_table(shipped: list[dict]) -> list[str]:
    """The markdown lines of the shipped policies' table, in the order given."""
    lines = ["| sensor | l0 | plant | env steps (budget) | wall s | stopped early at | mean reward | success | "
             "paper RL mean / success |", "|---|---|---|---|---|---|---|---|---|"]
    for r in shipped:
        p = r["paper"] or ("nan", "nan")
        plant = "rod" if r["pole_model"] == "uniform_rod" else "point mass"
        lines.append(f"| {r['sensor']} | {r['fixation']} | {plant} | {r['env_steps']:,} ({r['budget']:,}) | {r['wall_s']:.0f} | "
                     f"{r['stopped_early_at'] or '-'} | {r['mean_reward']:.1f} | {r['success_rate']:.2f} | "
                     f"{p[0]} / {p[1]} |")
    return lines


def distinct_runs(rows: list[dict]) -> list[dict]:
    """The rows of distinct training runs (a shipped policy is also in the ablation directory as
    the run it was copied from: the first of the same command, env steps, sensor and l0 stays),
    by sensor, l0 (descending), pole model and name."""
    runs, seen = [], set()
    for r in rows:
        key = (r["command"], r["env_steps"], r["sensor"], r["fixation"])
        if key not in seen:
            seen.add(key)
            runs.append(r)
    return sorted(runs, key=lambda r: (SENSOR_ORDER[r["sensor"]], -r["fixation"], r["pole_model"], r["name"]))


def ablation_table(runs: list[dict]) -> list[str]:
    """The markdown lines of the runs' table: observation, actor input, critics, budget, the
    BLOCK-step training-reward means, early stop and the evaluation after the run."""
    lines = ["| run | sensor, l0, pole | observation | actor input | critics read | budget | blocks | "
             "stopped early at | evaluation after the run |", "|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        n = r["networks"] or {}
        actor = "raw history / its spread" if "orders 0-0" in n.get("actor", "orders 0-0") else "difference basis"
        critics = "sim state" if n.get("critics", "").startswith("sim state") else "z history (as the actor)"
        lines.append(f"| {r['name']} | {r['sensor']}, {r['fixation']}, {r['pole_model']} | {r['observation']} | "
                     f"{actor} | {critics} | {r['budget']:,} | {' / '.join(f'{b:.0f}' for b in r['blocks'])} | "
                     f"{r['stopped_early_at'] or '-'} | {r['mean_reward']:.1f} at {r['env_steps']:,} steps |")
    return lines


def report_lines(shipped: list[dict], ablation: list[dict]) -> list[str]:
    """sac.md: the title, the shipped table, then the runs' table (true-z shipped and ablations)."""
    intro = ["# SAC policies (scripts/sac_report.py)", "",
             "Evaluation: 20 deterministic episodes in-process from the validation stream seeded 10,000 "
             "(never trained on; a run's later evaluations continue that stream).", ""]
    runs_intro = ["", "Ablations (same script, seed 0, batch 64; one change at a time against the row it names). "
                  f"blocks: mean training reward per {BLOCK:,}-step block, first 20,000 steps; observation: z = "
                  "the z history alone (Appendix F), z+uK = and the last K forces the policy sent:", ""]
    runs = distinct_runs([s for s in shipped if s["sensor"] == "true"] + ablation)
    return intro + shipped_table(shipped) + runs_intro + ablation_table(runs)


def plot_curves(rows: list[dict], png: str) -> None:
    """curves.png: per sensor, the running mean of 20 training rewards against env steps of each
    row with at least 20 episodes, l0 descending."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), sharey=True)
    for ax, sensor in zip(axes, SENSOR_ORDER):
        for r in sorted((r for r in rows if r["sensor"] == sensor), key=lambda r: -r["fixation"]):
            s, w = r["_curve"]
            if len(w) >= episode_log.WINDOW:
                rod = r["pole_model"] == "uniform_rod"
                ax.plot(s[episode_log.WINDOW - 1:], episode_log.running_mean(w), ":" if rod else "-",
                        label=f"l0 = {r['fixation']}" + (", rod" if rod else ""))
        ax.set_title(f"SAC, {sensor} z")
        ax.set_xlabel("env steps")
        ax.axhline(500, color="gray", lw=0.5)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("training reward (running mean of 20)")
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def write_report(out_dir: str = REPORT_DIR, policy_dir: str = POLICY_DIR,
                 ablation_dir: str = ABLATION_DIR) -> tuple[list[str], list[dict]]:
    """Write out_dir/sac.md and curves.png (module docstring); returns sac.md's lines and the
    rows (shipped by sensor and l0 descending, then the ablations by name), without "_curve".
    MissingPolicies if `policy_dir` holds no sac_*.json."""
    paper = paper_tab1()
    # the policy directory also holds the paper's protocol and the ladder (the SAC protocol report's)
    shipped = rows_in(policy_dir, paper, shipped_names())
    if not shipped:
        raise MissingPolicies(f"no SAC policy metadata in {policy_dir}: train with scripts/train_sac.py")
    ablation = rows_in(ablation_dir, paper)
    os.makedirs(out_dir, exist_ok=True)
    shipped.sort(key=lambda r: (r["pole_model"] != "point_mass", SENSOR_ORDER[r["sensor"]], -r["fixation"]))
    lines = report_lines(shipped, ablation)
    with open(os.path.join(out_dir, "sac.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    plot_curves(shipped, os.path.join(out_dir, "curves.png"))
    return lines, [{k: v for k, v in r.items() if k != "_curve"} for r in shipped + ablation]

