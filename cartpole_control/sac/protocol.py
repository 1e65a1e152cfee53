"""SAC by the paper's protocol beside ours (issue 39): the ladder of departures and Tab. 1's SAC
column by the paper's protocol.

The paper's agent (Sec. 3.3, Appendix F) reads the last H = 200 perceived z and nothing else,
with critics on the same observation. The shipped recipe (README, SAC) departs from it three
ways; the ladder adds them one at a time, each rung a configuration of scripts/train_sac.py:

  ============================  ==========  ===========  ======  ==================================
  rung                          critic      actor input  forces  train_sac.py flags
  ============================  ==========  ===========  ======  ==================================
  paper                         z history   raw          0       --critic z --actor-input raw --forces 0
  + asymmetric critic           sim state   raw          0       --actor-input raw --forces 0
  + own past forces             sim state   raw          10      --actor-input raw
  + difference basis (shipped)  sim state   differences  10      (none)
  ============================  ==========  ===========  ======  ==================================

Every run writes its policy with metadata (.json beside the .zip: env steps used, the
deterministic validation over 20 episodes); this module reads those files, and for the paper
column the sweep's 100 graph episodes (``scripts/sweep.py --sac-recipe paper``), into
reports/sac/paper_protocol.json with the schema of issue 39.
"""
from __future__ import annotations

import glob
import json
import os
from collections.abc import Sequence

import numpy as np

from cartpole_sim.cells import FIXATIONS, PLANT_LABEL, SENSORS
from cartpole_sim.paper import paper_tab1
from cartpole_sim.result_store import REPO_ROOT

from cartpole_control.sac import episode_log
from cartpole_control.sac.policy import POLICY_DIR
from cartpole_control.sac.training import TrainingConfig, Validation, policy_stem
from cartpole_control.synthesis.zero import ZeroController

RUNGS: tuple[tuple[str, dict], ...] = (
    ("paper", {"critic": "z", "actor_input": "raw", "forces": 0}),
    ("+ asymmetric critic", {"critic": "state", "actor_input": "raw", "forces": 0}),
    ("+ own past forces", {"critic": "state", "actor_input": "raw", "forces": 10}),
    ("+ difference basis (shipped)", {"critic": "state", "actor_input": "differences", "forces": 10}),
)
PAPER_RUNG = RUNGS[0][1]


def rung_config(rung: str, pole_model: str = "point_mass", policy_dir: str = POLICY_DIR) -> TrainingConfig:
    """The train_sac.py configuration of a rung (RUNGS) on a plant, its policies in policy_dir."""
    return TrainingConfig(**dict(RUNGS)[rung], pole_model=pole_model, out_dir=policy_dir)


def policy_record(sensor: str, fixation_m: float, config: TrainingConfig) -> dict | None:
    """The metadata train_sac.py wrote beside the policy of (cell, config); None if not trained."""
    path = policy_stem(sensor, fixation_m, config) + ".json"
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        record = json.load(fh)
    trained_on = record.get("trained_on")  # a transfer names the sensor it was trained on
    if isinstance(trained_on, dict) and trained_on.get("sensor") != sensor:
        return None
    return record


TREND_STEPS = 10_000  # env steps at each end of a run whose training episodes training_trend averages


def training_trend(stem: str, window: int = TREND_STEPS) -> dict | None:
    """From the episode log beside a policy (<stem>_episodes.csv): the training episodes run and
    the mean training reward of those ending in the run's first and last `window` env steps:
    whether the run was still learning when its budget ran out. None without a log."""
    path = stem + "_episodes.csv"
    if not os.path.exists(path):
        return None
    steps, rewards = episode_log.read_log(path)
    if len(steps) == 0:
        return None
    first, last = rewards[steps <= window], rewards[steps > steps[-1] - window]
    return {"episodes": int(len(steps)), "first": float(first.mean()) if len(first) else None,
            "last": float(last.mean())}


# The shipped depth policies are the true-z ones transferred (README, SAC), so the ladder's last
# rung on depth is trained on depth into its own directory, leaving the shipped policies alone:
#   python scripts/train_sac.py --fixations 1.0 --sensors depth --out-dir reports/sac/ladder_trained_on_depth
LADDER_POLICY_DIR = os.path.join(REPO_ROOT, "reports", "sac", "ladder_trained_on_depth")


def training_curve(stem: str, window: int = TREND_STEPS) -> list[float] | None:
    """From the episode log beside a policy: the mean training reward of the episodes ending in
    each successive `window` env steps (0-10k, 10k-20k, ...); None without a log. Rungs that ran
    different budgets compare at equal env steps on it."""
    path = stem + "_episodes.csv"
    if not os.path.exists(path):
        return None
    steps, rewards = episode_log.read_log(path)
    out = []
    for start in range(0, int(steps[-1]) if len(steps) else 0, window):
        sel = rewards[(steps > start) & (steps <= start + window)]
        out.append(round(float(sel.mean()), 1) if len(sel) else None)
    return out


def ladder_entries(sensors: Sequence[str] = ("true", "depth"), fixations: Sequence[float] = FIXATIONS,
                   pole_model: str = "point_mass", policy_dir: str = POLICY_DIR,
                   extra_dirs: Sequence[str] = ()) -> list[dict]:
    """One entry per (cell, rung) whose policy was trained on the cell's own perception:
    env steps used, the deterministic validation's mean reward and success rate. A rung whose
    policy in policy_dir is missing or a transfer is looked for in extra_dirs, in order; the entry
    names the policy it read (``policy``, relative to the repository)."""
    out = []
    for s in sensors:
        for f in fixations:
            for rung, _ in RUNGS:
                rec, stem = None, None
                for d in (policy_dir, *extra_dirs):
                    config = rung_config(rung, pole_model, d)
                    rec, stem = policy_record(s, f, config), policy_stem(s, f, config)
                    if rec is not None:
                        break
                if rec is None:
                    continue
                ev = rec["evaluation"]
                out.append({"sensor": s, "l0": f, "plant": pole_model, "rung": rung, "env_steps": rec["env_steps"],
                            "budget": rec["budget"]["env_steps"], "stopped_early": rec.get("stopped_early") is not None,
                            "mean_reward": ev["mean_reward"], "success_rate": ev["success_rate"],
                            "validation_episodes": ev["episodes"],
                            "training_reward_per_10k": training_curve(stem),
                            "policy": os.path.relpath(stem + ".zip", REPO_ROOT)})
    return out


def protocol_entries(sweep_results: Sequence[dict], policy_dir: str = POLICY_DIR) -> list[dict]:
    """One entry per paper-recipe SAC cell of a sweep (results.json of ``--sac-recipe paper``):
    its 100 graph episodes, beside the paper's SAC number and the env steps it trained for."""
    paper = paper_tab1()
    out = []
    for r in sweep_results:
        if r["controller"] != "sac" or r.get("sac_recipe") != "paper":
            continue
        pm = r.get("pole_model", "point_mass")
        config = TrainingConfig(**PAPER_RUNG, pole_model=pm, out_dir=policy_dir)
        rec = policy_record(r["sensor"], r["fixation"], config)
        trend = training_trend(policy_stem(r["sensor"], r["fixation"], config))
        ref = paper.get((r["fixation"], r["sensor"], "sac"))
        out.append({"sensor": r["sensor"], "l0": r["fixation"], "plant": pm, "observation": "z (H = 200)",
                    "critic": "z history", "trained_on": r["sensor"],
                    "env_steps": None if rec is None else rec["env_steps"], "episodes": r["episodes"],
                    "training_episodes": None if trend is None else trend["episodes"],
                    "training_reward_first_10k": None if trend is None else trend["first"],
                    "training_reward_last_10k": None if trend is None else trend["last"],
                    "mean_reward": r["mean_reward"], "success_rate": r["success_rate"], "stderr": r["stderr"],
                    "paper_mean_reward": None if ref is None else ref[0],
                    "paper_success_rate": None if ref is None else ref[1]})
    return sorted(out, key=lambda e: (e["plant"], SENSORS.index(e["sensor"]), -e["l0"]))


def ladder_table(entries: Sequence[dict]) -> str:
    """Markdown: a row per cell, a column per rung (mean reward, success, env steps)."""
    rungs = [r for r, _ in RUNGS]
    lines = ["| sensor | l0 | plant | " + " | ".join(rungs) + " |", "|---|---|---|" + "---|" * len(rungs)]
    cells = sorted({(e["sensor"], e["l0"], e["plant"]) for e in entries},
                   key=lambda c: (c[2], SENSORS.index(c[0]), -c[1]))
    for s, f, pm in cells:
        row = []
        for rung in rungs:
            e = next((e for e in entries if (e["sensor"], e["l0"], e["plant"], e["rung"]) == (s, f, pm, rung)), None)
            row.append("-" if e is None else
                       f"{e['mean_reward']:.1f} ({e['success_rate']:.2f}) at {e['env_steps']:,}")
        lines.append(f"| {s} | {f:.1f} | {PLANT_LABEL[pm]} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def curves_table(entries: Sequence[dict]) -> str:
    """Markdown: a row per (cell, rung), the mean training reward per 10,000 env steps."""
    width = max((len(e.get("training_reward_per_10k") or []) for e in entries), default=0)
    lines = ["| sensor | l0 | plant | rung | " + " | ".join(f"{10 * (k + 1)}k" for k in range(width)) + " |",
             "|---|---|---|---|" + "---|" * width]
    for e in entries:
        curve = e.get("training_reward_per_10k") or []
        cells = [("-" if v is None else f"{v:.0f}") for v in curve] + [""] * (width - len(curve))
        lines.append(f"| {e['sensor']} | {e['l0']:.1f} | {PLANT_LABEL[e['plant']]} | {e['rung']} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def rung_gains(entries: Sequence[dict]) -> list[dict]:
    """What each departure buys: per cell whose four rungs are all trained, the validation reward
    of each rung minus the rung before it (the first rung's gain is its own reward). The gains of
    a cell add up to the shipped recipe's reward."""
    rungs = [r for r, _ in RUNGS]
    out = []
    for cell in sorted({(e["sensor"], e["l0"], e["plant"]) for e in entries},
                       key=lambda c: (c[2], SENSORS.index(c[0]), -c[1])):
        by_rung = {e["rung"]: e["mean_reward"] for e in entries if (e["sensor"], e["l0"], e["plant"]) == cell}
        if not all(r in by_rung for r in rungs):
            continue
        rewards = [by_rung[r] for r in rungs]
        out.append({"sensor": cell[0], "l0": cell[1], "plant": cell[2],
                    "gains": dict(zip(rungs, [rewards[0]] + [b - a for a, b in zip(rewards, rewards[1:])]))})
    return out


def ladder_figure(entries: Sequence[dict], path: str) -> None:
    """Bars per cell, one per rung (validation mean reward), the env steps used on each bar."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rungs = [r for r, _ in RUNGS]
    groups = sorted({(e["sensor"], e["plant"]) for e in entries}, key=lambda g: (g[1], SENSORS.index(g[0])))
    fig, axes = plt.subplots(1, max(len(groups), 1), figsize=(4.5 * max(len(groups), 1), 3.8), squeeze=False)
    width = 0.8 / len(rungs)
    for ax, (sensor, plant) in zip(axes[0], groups):
        for k, rung in enumerate(rungs):
            es = sorted((e for e in entries if (e["sensor"], e["plant"], e["rung"]) == (sensor, plant, rung)),
                        key=lambda e: -e["l0"])
            xs = [FIXATIONS.index(e["l0"]) + (k - (len(rungs) - 1) / 2) * width for e in es]
            bars = ax.bar(xs, [e["mean_reward"] for e in es], width, label=rung, color=f"C{k}")
            for b, e in zip(bars, es):
                ax.text(b.get_x() + b.get_width() / 2, b.get_height() + 5, f"{e['env_steps'] / 1000:.0f}k",
                        ha="center", va="bottom", fontsize=6, rotation=90)
        ax.set_xticks(range(len(FIXATIONS)), [f"{f:.1f}" for f in FIXATIONS])
        ax.set_xlabel("fixation height l0 [m]")
        ax.set_ylabel("validation mean reward (20 episodes)")
        ax.set_ylim(0, 700)
        ax.set_title(f"{sensor}, {PLANT_LABEL[plant]}", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="upper left", ncol=2)
    fig.suptitle("SAC: the paper's protocol, then one departure at a time (label: env steps used)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def gains_table(gains: Sequence[dict]) -> str:
    rungs = [r for r, _ in RUNGS]
    lines = ["| sensor | l0 | plant | " + " | ".join(rungs) + " |", "|---|---|---|" + "---|" * len(rungs)]
    for g in gains:
        lines.append(f"| {g['sensor']} | {g['l0']:.1f} | {PLANT_LABEL[g['plant']]} | "
                     + " | ".join(f"{g['gains'][r]:+.1f}" if k else f"{g['gains'][r]:.1f}"
                                  for k, r in enumerate(rungs)) + " |")
    return "\n".join(lines)


def protocol_table(entries: Sequence[dict]) -> str:
    lines = ["| sensor | l0 | plant | env steps | training episodes (paper: 10,000) "
             "| training reward, first / last 10k steps | mean reward (se) | success | paper RL mean / success |",
             "|---|---|---|---|---|---|---|---|---|"]
    for e in entries:
        episodes = "-" if e.get("training_episodes") is None else f"{e['training_episodes']:,}"
        first, last = e.get("training_reward_first_10k"), e.get("training_reward_last_10k")
        trend = "-" if last is None else ("-" if first is None else f"{first:.1f}") + f" / {last:.1f}"
        paper = "-" if e["paper_mean_reward"] is None else f"{e['paper_mean_reward']:.2f} / {e['paper_success_rate']:.2f}"
        steps = "-" if e["env_steps"] is None else f"{e['env_steps']:,}"
        lines.append(f"| {e['sensor']} | {e['l0']:.1f} | {PLANT_LABEL[e['plant']]} | {steps} | {episodes} | {trend} "
                     f"| {e['mean_reward']:.1f} ({e['stderr']:.1f}) | {e['success_rate']:.2f} | {paper} |")
    return "\n".join(lines)


# Further seeds of the paper's protocol, each run with --seed K --out-dir <this directory K> so
# that the shipped seed-0 policies stay where the sweep reads them.
SEED_POLICY_DIR = os.path.join(REPO_ROOT, "reports", "sac", "paper_protocol_seed{seed}")


def seed_entries(seeds: Sequence[int] = (1, 2, 3), policy_dir: str = POLICY_DIR,
                 seed_dir: str = SEED_POLICY_DIR) -> list[dict]:
    """Per paper-protocol cell with a run of another seed: each seed's validation (20 episodes)
    and env steps, seed 0 read from policy_dir, seed K from seed_dir.format(seed=K)."""
    out = []
    for pm in ("uniform_rod", "point_mass"):
        for s in SENSORS:
            for f in FIXATIONS:
                runs = []
                for seed, d in [(0, policy_dir)] + [(k, seed_dir.format(seed=k)) for k in seeds]:
                    rec = policy_record(s, f, TrainingConfig(**PAPER_RUNG, pole_model=pm, out_dir=d))
                    if rec is not None:
                        runs.append({"seed": rec.get("seed", seed), "env_steps": rec["env_steps"],
                                     "mean_reward": rec["evaluation"]["mean_reward"],
                                     "success_rate": rec["evaluation"]["success_rate"]})
                if len(runs) > 1:
                    out.append({"sensor": s, "l0": f, "plant": pm, "runs": runs})
    return out


def seeds_table(entries: Sequence[dict]) -> str:
    lines = ["| sensor | l0 | plant | seed: validation mean reward (success) at env steps |",
             "|---|---|---|---|"]
    for e in entries:
        lines.append(f"| {e['sensor']} | {e['l0']:.1f} | {PLANT_LABEL[e['plant']]} | "
                     + "; ".join(f"{r['seed']}: {r['mean_reward']:.1f} ({r['success_rate']:.2f}) "
                                 f"at {r['env_steps']:,}" for r in e["runs"]) + " |")
    return "\n".join(lines)


# The paper's code (jingxixu/rl-vs-control) beside the paper's protocol as trained here: its
# actuator (a fifth of the commanded impulse, CartpoleParams.force_duty; docs/rod.md) and its
# model selection (the top checkpoints by running reward, best_checkpoints.py). Runs on the
# paper's actuator go to this directory, so the protocol's policies stay where the sweep reads them.
PAPER_ACTUATOR_DIR = os.path.join(REPO_ROOT, "reports", "sac", "paper_actuator")
PAPER_FORCE_DUTY = 0.2
# The runs beside the protocol: (actuator, force duty, policy directory, training seed). The
# held actuator's seed 0 is the shipped paper-protocol policy; other seeds are SEED_POLICY_DIR's.
PAPER_CODE_RUNS = (("held", 1.0, POLICY_DIR, 0), ("held", 1.0, SEED_POLICY_DIR.format(seed=1), 1),
                   ("paper's code", PAPER_FORCE_DUTY, PAPER_ACTUATOR_DIR, 0))
# run_graph.py's JSON line of a policy run through the graph (100 episodes, seed 0 as the sweep's
# cells), named for the policy: <policy file name without .zip>.json, in seed<K>/ for a run of
# training seed K > 0 (its policy files have seed 0's names)
PAPER_CODE_GRAPH_DIR = os.path.join(REPO_ROOT, "reports", "sac", "paper_code_graph")


def graph_record(policy_zip: str, graph_dir: str = PAPER_CODE_GRAPH_DIR) -> dict | None:
    """{mean_reward, success_rate, stderr, episodes} of the policy's graph run, or None."""
    path = os.path.join(graph_dir, os.path.basename(policy_zip)[:-len(".zip")] + ".json")
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        line = json.load(fh)
    return {k: line[k] for k in ("mean_reward", "success_rate", "stderr", "episodes")}


def selected_record(stem: str) -> tuple[str, dict] | None:
    """(path of the .zip, metadata) of the run's selected policy (<stem>_bestK, the largest K),
    or None."""
    paths = sorted(glob.glob(glob.escape(stem) + "_best*.json"),
                   key=lambda p: int(p[len(stem) + len("_best"):-len(".json")]))
    if not paths:
        return None
    with open(paths[-1]) as fh:
        return paths[-1][:-len(".json")] + ".zip", json.load(fh)


def paper_code_entries(runs=PAPER_CODE_RUNS, graph_dir: str = PAPER_CODE_GRAPH_DIR) -> list[dict]:
    """Per rod cell and run (actuator, seed) with a run on the paper's actuator or the paper's selection:
    the run's last policy and its selected one (validation, 20 episodes), env steps, episodes.
    A last policy is scored by its run's validation; the selection's figures (each candidate and
    the last policy on the same 20 episodes) come from <stem>_bestK.json."""
    paper = paper_tab1()
    out = []
    for s in SENSORS:
        for f in FIXATIONS:
            for label, duty, directory, seed in runs:
                graphs = graph_dir if seed == 0 else os.path.join(graph_dir, f"seed{seed}")
                config = TrainingConfig(**PAPER_RUNG, pole_model="uniform_rod", force_duty=duty, out_dir=directory)
                stem = policy_stem(s, f, config)
                rec, selected = policy_record(s, f, config), selected_record(stem)
                sel = None if selected is None else selected[1]
                if rec is None or (sel is None and duty == 1.0):
                    continue
                trend = training_trend(stem)
                ref = paper.get((f, s, "sac"))
                entry = {"sensor": s, "l0": f, "plant": "uniform_rod", "actuator": label, "force_duty": duty, "seed": seed,
                         "env_steps": rec["env_steps"], "training_episodes": None if trend is None else trend["episodes"],
                         "training_reward_last_10k": None if trend is None else trend["last"],
                         "last": {k: rec["evaluation"][k] for k in ("mean_reward", "success_rate")},
                         "last_graph": graph_record(stem + ".zip", graphs),
                         "selected": None, "paper_mean_reward": None if ref is None else ref[0]}
                if sel is not None:
                    chosen = sel["selection"]["chosen"]
                    entry["selected"] = {"k": len(sel["selection"]["candidates"]), "chosen_episode": chosen["episode"],
                                         "chosen_env_steps": chosen["env_steps"],
                                         "running_reward": chosen.get("running_reward"),
                                         "mean_reward": chosen["evaluation"]["mean_reward"],
                                         "success_rate": chosen["evaluation"]["success_rate"],
                                         "last_same_episodes": sel["selection"]["final"]["evaluation"]["mean_reward"],
                                         "graph": graph_record(selected[0], graphs)}
                out.append(entry)
    return out


def _graph(g: dict | None) -> str:
    return "-" if g is None else f"{g['mean_reward']:.1f} ({g['stderr']:.1f}), {g['success_rate']:.2f}"


def paper_code_table(entries: Sequence[dict]) -> str:
    lines = ["| sensor | l0 | actuator | seed | env steps | training episodes | training reward, last 10k steps "
             "| last policy: validation mean reward (success) | graph: mean (se), success "
             "| paper's selection: validation mean reward (success), chosen | graph: mean (se), success "
             "| paper's SAC |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in entries:
        sel = e["selected"]
        chosen = "-" if sel is None else (
            f"{sel['mean_reward']:.1f} ({sel['success_rate']:.2f}), "
            + ("the last policy" if sel["chosen_episode"] == "final" else
               f"episode {sel['chosen_episode']:,} (running reward {sel['running_reward']:.1f})")
            + f" of {sel['k']} kept")
        episodes = "-" if e["training_episodes"] is None else f"{e['training_episodes']:,}"
        trend = "-" if e["training_reward_last_10k"] is None else f"{e['training_reward_last_10k']:.1f}"
        paper = "-" if e["paper_mean_reward"] is None else f"{e['paper_mean_reward']:.2f}"
        lines.append(f"| {e['sensor']} | {e['l0']:.1f} | {e['actuator']} | {e['seed']} | {e['env_steps']:,} | {episodes} | {trend} "
                     f"| {e['last']['mean_reward']:.1f} ({e['last']['success_rate']:.2f}) | {_graph(e.get('last_graph'))} "
                     f"| {chosen} | {_graph(None if sel is None else sel.get('graph'))} | {paper} |")
    return "\n".join(lines)


def zero_force_baseline(pole_model: str = "uniform_rod") -> dict:
    """0 N every step, scored by the training script's validation (20 episodes, seed 0's
    stream) on true z: how long the pole takes to fall unaided, the floor a policy that
    learned anything should clear (the same for every sensor and l0: nothing is observed)."""
    with Validation("true", 1.0, pole_model) as validation:
        ev = validation(ZeroController())
    return {k: ev[k] for k in ("mean_reward", "success_rate", "stderr", "episodes")}


RISING = 1.02  # "still rising": the last fifth of a run's training reward over the fifth before, at least this ratio


def run_trend(stem: str, window: int = TREND_STEPS) -> dict | None:
    """The mean training reward of the last fifth of a run's env steps (10k blocks, at least one)
    against the fifth before, and whether it was still rising (ratio >= RISING) when the run
    stopped; None without a log of at least two blocks."""
    curve = [c for c in (training_curve(stem, window) or []) if c is not None]
    k = max(1, len(curve) // 5)
    if len(curve) < 2 * k:
        return None
    before, last = float(np.mean(curve[-2 * k:-k])), float(np.mean(curve[-k:]))
    return {"blocks": k, "before": round(before, 1), "last": round(last, 1), "rising": last >= RISING * before}


def target_entries(protocol: Sequence[dict], paper_code: Sequence[dict], policy_dir: str = POLICY_DIR,
                   seed_dir: str = SEED_POLICY_DIR) -> list[dict]:
    """Issue 39's target per rod cell: the best graph figure among its runs on the held
    actuator (seed 0's last policy from the sweep; every run's last and selected policy beside
    the protocol), whether it is at or above the paper's SAC within 2 standard errors, and, if not,
    whether that run's training reward was still rising when its budget ran out (run_trend)."""
    out = []
    for p in protocol:
        if p["plant"] != "uniform_rod" or p["paper_mean_reward"] is None:
            continue
        runs = [(0, "last policy", {k: p[k] for k in ("mean_reward", "stderr", "success_rate")}, p["env_steps"])]
        for e in paper_code:
            if (e["sensor"], e["l0"]) != (p["sensor"], p["l0"]) or e["force_duty"] != 1.0:
                continue
            if e["seed"] != 0 and e.get("last_graph"):
                runs.append((e["seed"], "last policy", e["last_graph"], e["env_steps"]))
            if e["selected"] and e["selected"].get("graph"):
                runs.append((e["seed"], "the paper's selection", e["selected"]["graph"], e["env_steps"]))
        seed, policy, g, steps = max(runs, key=lambda r: r[2]["mean_reward"])
        directory = policy_dir if seed == 0 else seed_dir.format(seed=seed)
        stem = policy_stem(p["sensor"], p["l0"], TrainingConfig(**PAPER_RUNG, pole_model="uniform_rod", out_dir=directory))
        met = g["mean_reward"] + 2 * g["stderr"] >= p["paper_mean_reward"]
        out.append({"sensor": p["sensor"], "l0": p["l0"], "seed": seed, "policy": policy, "env_steps": steps,
                    "mean_reward": g["mean_reward"], "stderr": g["stderr"], "success_rate": g["success_rate"],
                    "paper_mean_reward": p["paper_mean_reward"], "met": bool(met),
                    "gap_se": None if g["stderr"] <= 0 else (p["paper_mean_reward"] - g["mean_reward"]) / g["stderr"],
                    "trend": run_trend(stem)})
    return out


def target_table(entries: Sequence[dict]) -> str:
    lines = ["| sensor | l0 | best graph figure: mean (se), success | run | paper's SAC | within 2 se | "
             "training reward, fifth before / last fifth of the run | reason |", "|---|---|---|---|---|---|---|---|"]
    for e in entries:
        t = e["trend"]
        trend = "-" if t is None else f"{t['before']:.1f} / {t['last']:.1f}"
        reason = "-" if e["met"] else ("no log" if t is None else
                                       "budget: still rising" if t["rising"] else "level: not budget alone")
        lines.append(f"| {e['sensor']} | {e['l0']:.1f} | {e['mean_reward']:.1f} ({e['stderr']:.1f}), "
                     f"{e['success_rate']:.2f} | seed {e['seed']}, {e['policy']}, {e['env_steps']:,} env steps | "
                     f"{e['paper_mean_reward']:.2f} | "
                     + ("yes" if e["met"] else f"no ({e['gap_se']:.1f} se short)") + f" | {trend} | {reason} |")
    return "\n".join(lines)


def write_report(out: str = os.path.join(REPO_ROOT, "reports", "sac"), sweeps: Sequence[str] = (),
                 command: str = "python scripts/sac_protocol_report.py") -> str:
    """reports/sac/paper_protocol.{json,md} from the policies' metadata and the given sweep
    results.json files (paper-recipe SAC cells); returns the JSON path."""
    results = []
    for path in sweeps:
        with open(path) as fh:
            results += json.load(fh)
    ladder = (ladder_entries(extra_dirs=(LADDER_POLICY_DIR,))
              + ladder_entries(("true",), FIXATIONS, "uniform_rod"))
    protocol = protocol_entries(results)
    gains = rung_gains(ladder)
    seeds = seed_entries()
    paper_code = paper_code_entries()
    for e in paper_code:  # a held-actuator run's last policy is the protocol's: its graph figure is the sweep's
        same = [p for p in protocol if (p["sensor"], p["l0"], p["plant"]) == (e["sensor"], e["l0"], e["plant"])]
        if e["force_duty"] == 1.0 and e["last_graph"] is None and same:
            e["last_graph"] = {k: same[0][k] for k in ("mean_reward", "success_rate", "stderr", "episodes")}
    target = target_entries(protocol, paper_code)
    zero = zero_force_baseline()
    zero_graph = graph_record("zero_rod.zip")  # run_graph.py --controller zero --pole-model uniform_rod --seed 0
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "paper_protocol.json")
    with open(path, "w") as fh:
        json.dump({"command": command, "sweeps": [os.path.relpath(p, REPO_ROOT) for p in sweeps],
                   "rungs": {r: c for r, c in RUNGS}, "paper_protocol": protocol, "ladder": ladder,
                   "gains": gains, "seeds": seeds, "paper_code": paper_code, "target": target, "zero_force_rod": zero,
                   "zero_force_rod_graph": zero_graph}, fh, indent=1)
    ladder_figure(ladder, os.path.join(out, "ladder.png"))
    with open(os.path.join(out, "paper_protocol.md"), "w") as fh:
        fh.write("# SAC by the paper's protocol, and the ladder of departures\n\n"
                 f"`{command}` (cartpole_control/sac/protocol.py). The paper's protocol (Appendix F): the "
                 "last 200 perceived z alone, raw (divided by its spread), critics on the same history, "
                 "trained on the cell's own perception with the paper's reward and episode rules "
                 "(`scripts/train_sac.py --critic z --actor-input raw --forces 0`); each policy ran 100 "
                 "episodes through the ROS graph (`scripts/sweep.py --sac-recipe paper`).\n\n"
                 + protocol_table(protocol) + "\n\n## The target on the rod (issue 39)\n\nEvery rod cell at or "
                 "above the paper's SAC within 2 standard errors, or the measured reason: per cell the best "
                 "graph figure (100 episodes, seed 0) of its runs on the held actuator (seed 0's last policy, "
                 "the sweep's; every run's last and selected policy of the section on the paper's code "
                 f"below), and whether that run was still learning when it stopped: the mean training reward "
                 f"of the last fifth of its env steps against the fifth before (10,000-step blocks), 'still "
                 f"rising' at a ratio of {RISING:.2f} or more.\n\n" + target_table(target)
                 + "\n\n## The ladder\n\nOne departure added per column, "
                 "left to right, from the paper's recipe to the shipped one; mean reward (success "
                 "rate) of the deterministic "
                 "validation (20 episodes, the training script's) at the env steps the run used. '-': "
                 "not trained yet. On depth every rung is trained on the depth CNN's estimates; the last "
                 "rung's depth policies are in `reports/sac/ladder_trained_on_depth/` (the shipped depth "
                 "policies are the true-z ones transferred). Figure: `ladder.png`.\n\n" + ladder_table(ladder) + "\n\n"
                 "## What each departure buys\n\nPer cell with all four rungs trained: the paper rung's "
                 "reward, then each rung's reward minus the one before (they add up to the shipped "
                 "recipe's). One seed (0) a rung, so a difference is one draw, not a mean over seeds.\n\n"
                 + (gains_table(gains) if gains else "No cell has all four rungs yet.") + "\n\n"
                 "## Training reward at equal env steps\n\nThe rungs ran different budgets (the shipped "
                 "recipe stops early at 490); the mean training reward (stochastic policy) of the "
                 "episodes ending in each 10,000 env steps compares them step for step.\n\n"
                 + curves_table(ladder) + "\n\n"
                 "## Seeds\n\nThe paper's protocol with other training seeds (`--seed K --out-dir "
                 "reports/sac/paper_protocol_seedK`); validation as in the ladder, at the env steps each run used.\n\n"
                 + (seeds_table(seeds) if seeds else "No cell has a second seed yet.") + "\n\n"
                 "## The paper's code beside the protocol\n\nTwo things the paper's code "
                 "(jingxixu/rl-vs-control) did that the protocol above does not: its actuator gave the cart "
                 "a fifth of the commanded impulse (TORQUE_CONTROL set once before 5 PyBullet sub-steps acts "
                 "on the first; `--force-duty 0.2`, docs/rod.md), and it kept checkpoints every 10 episodes "
                 "and evaluated those with the best running reward (mean of the last 100 training episodes; "
                 "train_rl_sac.py, evaluate_best_models.py: the top 20); `--select-best K` keeps the top K, "
                 "scores them and the last policy on the same 20 validation episodes and ships the best as "
                 "`<policy>_bestK`. Rod, the paper's protocol otherwise. Validation figures are the "
                 "training script's 20 episodes (the selection's are biased up: it picked the best of them); "
                 "graph figures are 100 fresh episodes, seed 0 as the sweep's cells (`python "
                 "scripts/run_graph.py --controller sac --sac-recipe paper --sac-policy <zip> --sensor <s> "
                 "--fixation <l0> --pole-model uniform_rod [--force-duty 0.2] --episodes 100 --seed 0 --quiet "
                 "> reports/sac/paper_code_graph/<policy>.json`). A resumed run keeps checkpoints only from "
                 "its resumption on. Doing nothing "
                 f"(0 N every step) survives {zero['mean_reward']:.1f} (se {zero['stderr']:.1f}) steps on "
                 "the rod in the same validation episodes, whatever the sensor and l0"
                 + ("" if zero_graph is None else f", and {zero_graph['mean_reward']:.1f} (se "
                    f"{zero_graph['stderr']:.1f}) on the 100 graph episodes of seed 0 (`python scripts/run_graph.py "
                    "--controller zero --pole-model uniform_rod --episodes 100 --seed 0 --quiet`, "
                    "`reports/sac/paper_code_graph/zero_rod.json`)") + ".\n\n"
                 + (paper_code_table(paper_code) if paper_code else "No run on the paper's actuator or with "
                    "the paper's selection yet.") + "\n")
    return path
