"""The report of an evaluation sweep: cells pooled over seeds, the paper's trends, Tab. 1, Fig. 2.

``aggregate`` pools a sweep's cell records (cartpole_sim/experiments/sweep.py) per (fixation, sensor,
controller, pole model) and adds the H-infinity controller's Theorem 1 bound and achieved
||T||inf (from its shipped record) and the paper's Tab. 1 numbers; ``trends`` checks the
paper's three trends (Sec. 5) per controller and plant; ``report`` writes results.json,
summary.json, tab1.md and fig2.png. ``missing_models`` names the shipped files a grid needs
that are not there.
"""
from __future__ import annotations

import json
import os

import numpy as np

from cartpole_sim.cells import DEFAULT_POLE_MODEL, PLANT_LABEL, SENSORS
from cartpole_sim.plant.episode import score
from cartpole_sim.paper import paper_tab1
from cartpole_sim.result_store import REPO_ROOT, display_path

ROOT = REPO_ROOT  # the repository
PLOT_CONTROLLERS = ("sac", "hinf", "mpc", "scheduled")


def missing_models(cells) -> list[str]:
    """Shipped files the cells need that are not there, each with how to make it."""
    from cartpole_control.synthesis.hinf import controller_path
    from cartpole_control.synthesis.mpc import mpc_path
    from cartpole_control.sac.policy import policy_path
    from cartpole_perception.estimator import model_path

    need = set()
    for c in cells:
        flag = "" if c.pole_model == DEFAULT_POLE_MODEL else f" --pole-model {c.pole_model}"
        if c.sensor != "true":
            need.add((model_path(c.sensor, c.fixation), "scripts/train_perception.py"))
        if c.controller_file:
            need.add((c.controller_file, "the command that wrote it"))
        elif c.controller == "sac":
            recipe = "" if c.sac_recipe == "shipped" else " --critic z --actor-input raw --forces 0"
            need.add((policy_path(c.sensor, c.fixation, c.pole_model, c.sac_recipe),
                      "scripts/train_sac.py" + flag + recipe))
        elif c.controller == "hinf":
            need.add((controller_path(c.sensor, c.fixation, pole_model=c.pole_model),
                      "scripts/synthesize.py" + flag))
        elif c.controller in ("mpc", "scheduled"):
            need.add((mpc_path(c.sensor, c.fixation, c.pole_model),
                      f"scripts/design_mpc.py --sensors {c.sensor} --fixations {c.fixation:g}" + flag))
    return sorted(f"{p} (made by {how})" for p, how in need if not os.path.exists(p))


def aggregate(records: list[dict]) -> list[dict]:
    """Pool the seeds of each (fixation, sensor, controller, pole model, SAC recipe, label); add
    the shipped H-infinity controller's bound and norm, and for a SAC cell the bound and the norm
    of the policy's local loop (its linearization at the upright equilibrium closed with the
    sim's linearization, studies/local_loops.py: ``sac_local_T``, None where that loop is
    unstable; left out when the policy is no longer there). Records made before the rod existed name no pole model (point mass), before the
    recipes no recipe (the shipped one)."""
    from cartpole_control.sac.policy import policy_path
    from cartpole_control.studies.local_loops import sac_local_loop
    from cartpole_control.synthesis.hinf import controller_path

    groups: dict[tuple, list[dict]] = {}
    for r in records:
        key = (r["fixation"], r["sensor"], r["controller"], r.get("pole_model", DEFAULT_POLE_MODEL),
               r.get("sac_recipe", "shipped"), r.get("label", ""))
        groups.setdefault(key, []).append(r)
    paper = paper_tab1()
    out = []
    for (f, s, c, pm, recipe, label), recs in groups.items():
        rewards = [x for r in recs for x in r["rewards"]]
        steps, wall = sum(r["steps"] for r in recs), sum(r["steps"] / r["steps_per_s"] for r in recs)
        cell = {"fixation": f, "sensor": s, "controller": c, "pole_model": pm,
                "seeds": sorted(r["seed"] for r in recs),
                **score(rewards), "steps": steps, "steps_per_s": steps / wall if wall else 0.0}
        if c == "sac":
            cell["sac_recipe"] = recipe
        if label:
            cell["label"] = label
        cell["series"] = series(cell)
        if c == "hinf" and not label:
            path = controller_path(s, f, pole_model=pm)
            with open(path) as fh:
                rec = json.load(fh)
            cell.update({"bound": rec["bound"], "hinf_T": rec["hinf_T"], "hinf_method": rec["method"],
                         "hinf_controller": os.path.relpath(path, ROOT)})
        if c == "sac" and not label and os.path.exists(policy_path(s, f, pm, recipe)):
            loop = sac_local_loop(s, f, pm, recipe)
            cell.update({"bound": loop["bound"], "sac_local_T": loop["t_inf"]})
        if (f, s, c) in paper:
            cell["paper_mean_reward"], cell["paper_success_rate"] = paper[(f, s, c)]
        out.append(cell)
    return out


def series(cell: dict) -> str:
    """The name a cell's controller goes by in tables and trends: 'hinf', 'sac', and for a SAC
    recipe other than the shipped one or a labelled controller file 'sac (paper)', 'hinf (label)'."""
    extra = [v for v in (cell.get("sac_recipe", "shipped"), cell.get("label", "")) if v and v != "shipped"]
    return cell["controller"] + "".join(f" ({v})" for v in extra)


def _get(cells, f, s, c):
    return next((x for x in cells if x["fixation"] == f and x["sensor"] == s and series(x) == c), None)


def trends(cells: list[dict]) -> list[dict]:
    """The paper's three trends (Sec. 5), each checked per controller and plant, said held or not.

    A step 'a is not better than b' holds when mean(a) <= mean(b) + 2 standard errors of the
    difference (sampling noise); a trend holds when every such step in it holds. Each trend
    names its pole_model.
    """
    out = []
    for pm in sorted({x.get("pole_model", DEFAULT_POLE_MODEL) for x in cells}):
        plant = [x for x in cells if x.get("pole_model", DEFAULT_POLE_MODEL) == pm]
        out += [{**t, "pole_model": pm} for t in _plant_trends(plant)]
    return out


def _plant_trends(cells: list[dict]) -> list[dict]:
    fixes = sorted({x["fixation"] for x in cells}, reverse=True)
    sensors = [s for s in SENSORS if any(x["sensor"] == s for x in cells)]
    out = []

    def ordering(trend, c, pairs):
        """pairs: (harder cell's label, harder (f, s), easier label, easier (f, s)); the trend
        holds when no harder cell beats its easier one by more than the sampling noise."""
        steps, fails = 0, []
        for la, (fa, sa), lb, (fb, sb) in pairs:
            a, b = _get(cells, fa, sa, c), _get(cells, fb, sb, c)
            if a and b:
                steps += 1
                if a["mean_reward"] > b["mean_reward"] + 2 * float(np.hypot(a["stderr"], b["stderr"])):
                    fails.append(f"{la} {a['mean_reward']:.1f} > {lb} {b['mean_reward']:.1f}")
        return {"trend": trend, "controller": c, "checked": steps, "held": steps > 0 and not fails,
                "exceptions": fails}

    for c in sorted({series(x) for x in cells}):
        if len(fixes) > 1:
            out.append(ordering("worse with lower l0", c, [
                (f"{s}: l0 {lo}", (lo, s), f"l0 {hi}", (hi, s)) for s in sensors for hi, lo in zip(fixes, fixes[1:])]))
        if len(sensors) > 1:
            out.append(ordering("worse from true z to depth to RGB", c, [
                (f"l0 {f}: {bad}", (f, bad), good, (f, good)) for f in fixes for good, bad in zip(sensors, sensors[1:])]))
        if len(fixes) > 1 and len(sensors) > 1:
            hi = 1.0 if 1.0 in fixes else fixes[0]
            lo = 0.8 if 0.8 in fixes and hi != 0.8 else fixes[-1]  # the paper compares 1.0 and 0.8
            gaps = {}
            for f in (hi, lo):
                best, worst = _get(cells, f, sensors[0], c), _get(cells, f, sensors[-1], c)
                if best and worst:
                    gaps[f] = best["mean_reward"] - worst["mean_reward"]
            if len(gaps) == 2:
                out.append({"trend": f"the {sensors[0]}-to-{sensors[-1]} gap wider at l0 {lo} than at {hi}",
                            "controller": c, "checked": 1, "held": gaps[lo] > gaps[hi],
                            "exceptions": [] if gaps[lo] > gaps[hi] else
                            [f"gap {gaps[lo]:.1f} at l0 {lo} vs {gaps[hi]:.1f} at l0 {hi}"],
                            "gaps": {str(k): v for k, v in gaps.items()}})
    return out


def markdown(cells: list[dict], checks: list[dict], meta: dict) -> str:
    lines = [f"# Tab. 1: mean reward and success rate over {meta['episodes']} episodes a seed "
             f"(seeds {meta['seeds']})", "",
             f"Command: `{meta['command']}`  ", f"Machine: {meta['machine']}; wall time {meta['wall_s']:.0f} s "
             f"for the cells run by that command.", "",
             "| l0 | observation | controller | mean reward | success | p25 / p50 / p75 | paper reward | paper success | steps/s | bound / ‖T‖∞ |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    order = {s: i for i, s in enumerate(SENSORS)}
    plants = sorted({x.get("pole_model", DEFAULT_POLE_MODEL) for x in cells})
    if plants != [DEFAULT_POLE_MODEL]:
        lines[0] += ", plant: " + ", ".join(PLANT_LABEL[p] for p in plants)
    for x in sorted(cells, key=lambda x: (x.get("pole_model", DEFAULT_POLE_MODEL), -x["fixation"],
                                          order[x["sensor"]], series(x))):
        paper = (f"{x['paper_mean_reward']:.2f} | {x['paper_success_rate']:.2f}"
                 if "paper_mean_reward" in x else "- | -")
        hinf = ""
        if "hinf_T" in x:
            hinf = f"{x['bound']:.2f} / {x['hinf_T']:.2f}"
        elif "sac_local_T" in x:  # the policy's local loop (its linearization; studies/local_loops.py)
            local = "unstable" if x["sac_local_T"] is None else f"{x['sac_local_T']:.2f}"
            hinf = f"{x['bound']:.2f} / {local} (local loop)"
        sensor = x["sensor"] + ("" if x.get("pole_model", DEFAULT_POLE_MODEL) == DEFAULT_POLE_MODEL else ", rod")
        lines.append(f"| {x['fixation']:.1f} | {sensor} | {series(x)} | {x['mean_reward']:.2f} "
                     f"± {x['stderr']:.2f} | {x['success_rate']:.2f} | {x['p25']:.0f} / {x['p50']:.0f} / "
                     f"{x['p75']:.0f} | {paper} | {x['steps_per_s']:.0f} | {hinf} |")
    lines += ["", "± is the standard error of the mean. Paper: Tab. 1 (H-infinity entries there are "
              "medians over 7 datasets; ours is the one shipped controller per cell). Bound / ‖T‖∞: the "
              "Theorem 1 bound and the controller's norm with the sim's linearization; on SAC rows the "
              "norm of the policy's local loop (linearized at the upright equilibrium; reports/limits).", "",
              "## Trends (paper Sec. 5)", ""]
    for t in checks:
        state = "held" if t["held"] else "did not hold"
        extra = f" ({'; '.join(t['exceptions'])})" if t["exceptions"] else ""
        plant = "" if len(plants) == 1 else f" ({PLANT_LABEL[t['pole_model']]})"
        lines.append(f"- {t['controller']}{plant}: {t['trend']}: **{state}** over {t['checked']} comparisons{extra}")
    return "\n".join(lines) + "\n"


def plot(cells: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    colors = {"true": "tab:blue", "depth": "tab:orange", "rgb": "tab:green"}
    styles = {"sac": "-o", "hinf": "--s", "mpc": "-.^", "scheduled": ":v"}
    plants = sorted({x.get("pole_model", DEFAULT_POLE_MODEL) for x in cells})
    for pm in plants:
        for s in SENSORS:
            names = sorted({series(x) for x in cells if x["controller"] in PLOT_CONTROLLERS},
                           key=lambda n: (PLOT_CONTROLLERS.index(n.split(" ")[0]), n))
            for c in names:
                xs = sorted((x for x in cells if x["sensor"] == s and series(x) == c
                             and x.get("pole_model", DEFAULT_POLE_MODEL) == pm), key=lambda x: x["fixation"])
                if not xs:
                    continue
                f = [x["fixation"] for x in xs]
                label = f"{c}, {s}" + ("" if len(plants) == 1 else f", {PLANT_LABEL[pm]}")
                mfc = None if pm == DEFAULT_POLE_MODEL else "none"
                fmt = styles[xs[0]["controller"]] if c in PLOT_CONTROLLERS else styles[xs[0]["controller"]][1:] + ":"
                axes[0].errorbar(f, [x["mean_reward"] for x in xs], yerr=[x["stderr"] for x in xs],
                                 fmt=fmt, color=colors[s], label=label, capsize=2, mfc=mfc)
                axes[1].plot(f, [x["success_rate"] for x in xs], fmt, color=colors[s], label=label, mfc=mfc)
    for ax, name in zip(axes, ("mean reward (steps survived)", "success rate")):
        ax.set_xlabel("fixation height l0 [m]")
        ax.set_ylabel(name)
        ax.invert_xaxis()
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Fig. 2: performance against fixation height, by observation and controller")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(out_dir: str, records: list[dict], meta: dict) -> dict:
    cells = aggregate(records)
    checks = trends(cells)
    with open(os.path.join(out_dir, "results.json"), "w") as f:
        json.dump(cells, f, indent=1)
    with open(os.path.join(out_dir, "summary.json"), "w") as f:
        json.dump({"meta": meta, "trends": checks}, f, indent=1)
    with open(os.path.join(out_dir, "tab1.md"), "w") as f:
        f.write(markdown(cells, checks, meta))
    plot(cells, os.path.join(out_dir, "fig2.png"))
    return {"cells": cells, "trends": checks}


def run_and_report(cells, out_dir: str, bag_root: str, command: str, options=None, fresh: bool = False,
                   report_only: bool = False, store_dir: str | None = None) -> dict:
    """Run the cells without a record of their current provenance in STORE/cells.jsonl (tqdm
    bars of cells and steps; store_dir defaults to out_dir), then write the report of every
    cell of the grid stored there into out_dir. report_only: no run; the report is of the
    stored records whatever their provenance (the meta counts those of other code or inputs)
    and keeps the meta (command, machine, wall time) of the run that made it. Returns
    report()'s dict with "meta". options: sweep.SweepOptions (None: the defaults).
    KeyboardInterrupt propagates with the finished cells stored."""
    import platform
    import time

    from tqdm import tqdm

    from collections import Counter

    from cartpole_sim.experiments.sweep import (SweepOptions, cell_resources, code_version, provenance, run_sweep,
                                                sweep_store)

    options = options or SweepOptions()
    if fresh and report_only:
        raise ValueError("fresh and report_only exclude each other")
    t0 = time.monotonic()
    os.makedirs(out_dir, exist_ok=True)
    store = sweep_store(store_dir or out_dir)
    if fresh and os.path.exists(store.path):
        os.remove(store.path)
    done = store.load()
    if report_only:
        records = [done[c.key] for c in cells if c.key in done]
        if not records:  # never overwrite a report with an empty one
            raise FileNotFoundError(f"no finished cell of this grid in {store.path}: run the sweep "
                                    f"first (the same command without --report-only)")
    else:
        bar_cells = tqdm(total=len(cells), desc="cells", unit="cell", position=0)
        bar_steps = tqdm(desc="steps", unit="step", position=1)
        finished_steps = [0]
        per_node = Counter()  # cells done by each Ray node (records of the ray backend name it)

        def on_result(rec):
            finished_steps[0] += rec["steps"]
            bar_cells.update(1)
            nodes = ""
            if rec.get("node"):
                per_node[rec["node"]] += 1
                nodes = " | " + ", ".join(f"{n}: {k}" for n, k in sorted(per_node.items()))
            bar_cells.set_postfix_str(f"{rec['key']}: {rec['mean_reward']:.1f}{nodes}")

        def on_progress(running_steps):
            bar_steps.n = finished_steps[0] + running_steps
            bar_steps.refresh()

        try:
            records = run_sweep(cells, store_dir or out_dir, options, bag_root=bag_root, on_result=on_result,
                                on_progress=on_progress)
        finally:
            bar_cells.close()
            bar_steps.close()
    code = code_version()
    cell_of = {c.key: c for c in cells}
    stale = sorted(r["key"] for r in records if r.get("provenance") != provenance(cell_of[r["key"]], code))
    meta = {"command": command, "episodes": cells[0].episodes if cells else 0,
            "seeds": sorted({c.seed for c in cells}), "backend": options.backend, "wall_s": time.monotonic() - t0,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
            "store": display_path(store.path),
            "cell_resources": {c.key: cell_resources(c) for c in cells}}
    previous = os.path.join(out_dir, "summary.json")
    if report_only and os.path.exists(previous):
        with open(previous) as f:
            meta = json.load(f)["meta"]  # the run's command, machine and wall time, not this rewrite
    meta["cells_of_other_code_or_inputs"] = stale
    if not report_only:
        # per cell, the graph's start-up [s]: launch to first frame (run_graph's startup_s)
        meta["startup_s"] = {r["key"]: r.get("startup_s") for r in records}
    return {**report(out_dir, records, meta), "meta": meta}
