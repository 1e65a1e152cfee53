#!/usr/bin/env python3
"""Evaluation sweep: fixation x observation x controller x seed, through the ROS graph.

Every cell runs the graph in lockstep (sim -> perception -> controller -> sim) with the shipped
perception model and controller, on its own ROS_DOMAIN_ID, is recorded to BAGS/<cell>/
(rosbag2 MCAP; BAGS defaults to bags/sweep/<name of OUT>/; camera images only with
--bag-images) and is scored from that bag (cartpole_sim/sweep.py). Finished cells are appended to OUT/cells.jsonl as they finish: a
crash or Ctrl-C loses no finished cell, and rerunning the same command resumes.

The report (written after the run, or alone with --report-only) in OUT:
  results.json  a list, one object per (fixation, sensor, controller), the seeds pooled:
                episodes, mean_reward, success_rate, p25, p50, p75, stderr, steps_per_s;
                H-infinity cells also the Theorem 1 bound and the controller's achieved
                ||T||inf (from its record); the paper's Tab. 1 numbers beside ours;
  summary.json  the run (command, machine, wall time) and the trend checks;
  tab1.md       Tab. 1 (mean reward, success rate) ours against the paper, and the trends;
  fig2.png      mean reward and success rate against l0, per observation and controller.

Backends: local (a process pool, --workers, default one cell per CPU) and ray (--backend ray;
--address auto joins a running Ray cluster, no address starts a local Ray instance).

Examples:
  python scripts/sweep.py --fixations 0.9 --sensors depth --controllers sac hinf --episodes 20
  python scripts/sweep.py --episodes 100 --out reports/sweep          # the paper's full grid
  python scripts/sweep.py --backend ray --address auto --out reports/sweep
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cartpole_sim.episode import score  # noqa: E402
from cartpole_sim.paper import paper_tab1  # noqa: E402
from cartpole_sim.sweep import BACKENDS, ResultStore, grid, run_sweep  # noqa: E402

SENSORS = ("true", "depth", "rgb")
CONTROLLERS = ("sac", "hinf")


def missing_models(cells) -> list[str]:
    """Shipped files the cells need that are not there, each with how to make it."""
    from cartpole_control.hinf import controller_path
    from cartpole_control.sac import policy_path
    from cartpole_perception.estimator import model_path

    need = set()
    for c in cells:
        if c.sensor != "true":
            need.add((model_path(c.sensor, c.fixation), "scripts/train_perception.py"))
        if c.controller == "sac":
            need.add((policy_path(c.sensor, c.fixation), "scripts/train_sac.py"))
        elif c.controller == "hinf":
            need.add((controller_path(c.sensor, c.fixation), "scripts/synthesize.py"))
    return sorted(f"{p} (made by {how})" for p, how in need if not os.path.exists(p))


def aggregate(records: list[dict]) -> list[dict]:
    """Pool the seeds of each (fixation, sensor, controller); add H-infinity's bound and norm."""
    from cartpole_control.hinf import controller_path

    groups: dict[tuple, list[dict]] = {}
    for r in records:
        groups.setdefault((r["fixation"], r["sensor"], r["controller"]), []).append(r)
    paper = paper_tab1()
    out = []
    for (f, s, c), recs in groups.items():
        rewards = [x for r in recs for x in r["rewards"]]
        steps, wall = sum(r["steps"] for r in recs), sum(r["steps"] / r["steps_per_s"] for r in recs)
        cell = {"fixation": f, "sensor": s, "controller": c, "seeds": sorted(r["seed"] for r in recs),
                **score(rewards), "steps": steps, "steps_per_s": steps / wall if wall else 0.0}
        if c == "hinf":
            path = controller_path(s, f)
            with open(path) as fh:
                rec = json.load(fh)
            cell.update({"bound": rec["bound"], "hinf_T": rec["hinf_T"], "hinf_method": rec["method"],
                         "hinf_controller": os.path.relpath(path, ROOT)})
        if (f, s, c) in paper:
            cell["paper_mean_reward"], cell["paper_success_rate"] = paper[(f, s, c)]
        out.append(cell)
    return out


def _get(cells, f, s, c):
    return next((x for x in cells if x["fixation"] == f and x["sensor"] == s and x["controller"] == c), None)


def trends(cells: list[dict]) -> list[dict]:
    """The paper's three trends (Sec. 5), each checked per controller and said held or not.

    A step 'a is not better than b' holds when mean(a) <= mean(b) + 2 standard errors of the
    difference (sampling noise); a trend holds when every such step in it holds.
    """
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

    for c in sorted({x["controller"] for x in cells}):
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
    for x in sorted(cells, key=lambda x: (-x["fixation"], order[x["sensor"]], x["controller"])):
        paper = (f"{x['paper_mean_reward']:.2f} | {x['paper_success_rate']:.2f}"
                 if "paper_mean_reward" in x else "- | -")
        hinf = f"{x['bound']:.2f} / {x['hinf_T']:.2f}" if "bound" in x else ""
        lines.append(f"| {x['fixation']:.1f} | {x['sensor']} | {x['controller']} | {x['mean_reward']:.2f} "
                     f"± {x['stderr']:.2f} | {x['success_rate']:.2f} | {x['p25']:.0f} / {x['p50']:.0f} / "
                     f"{x['p75']:.0f} | {paper} | {x['steps_per_s']:.0f} | {hinf} |")
    lines += ["", "± is the standard error of the mean. Paper: Tab. 1 (H-infinity entries there are "
              "medians over 7 datasets; ours is the one shipped controller per cell).", "",
              "## Trends (paper Sec. 5)", ""]
    for t in checks:
        state = "held" if t["held"] else "did not hold"
        extra = f" ({'; '.join(t['exceptions'])})" if t["exceptions"] else ""
        lines.append(f"- {t['controller']}: {t['trend']}: **{state}** over {t['checked']} comparisons{extra}")
    return "\n".join(lines) + "\n"


def plot(cells: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    colors = {"true": "tab:blue", "depth": "tab:orange", "rgb": "tab:green"}
    styles = {"sac": "-o", "hinf": "--s"}
    for s in SENSORS:
        for c in CONTROLLERS:
            xs = sorted((x for x in cells if x["sensor"] == s and x["controller"] == c), key=lambda x: x["fixation"])
            if not xs:
                continue
            f = [x["fixation"] for x in xs]
            axes[0].errorbar(f, [x["mean_reward"] for x in xs], yerr=[x["stderr"] for x in xs],
                             fmt=styles[c], color=colors[s], label=f"{c}, {s}", capsize=2)
            axes[1].plot(f, [x["success_rate"] for x in xs], styles[c], color=colors[s], label=f"{c}, {s}")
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7])
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(SENSORS))
    ap.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    ap.add_argument("--episodes", type=int, default=100, help="episodes per cell and seed (paper: 100)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds of the initial states")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "sweep"), metavar="DIR")
    ap.add_argument("--backend", choices=BACKENDS, default="local")
    ap.add_argument("--address", default=None, help="ray: a cluster address ('auto' joins a running one)")
    ap.add_argument("--workers", type=int, default=None, help="local: cells at once (default: CPUs)")
    ap.add_argument("--bags", default=None, metavar="DIR",
                    help="where the cells' bags go (default bags/sweep/<name of OUT>; bags/ is not committed)")
    ap.add_argument("--bag-images", action="store_true", help="also record the camera images")
    ap.add_argument("--timeout", type=float, default=None, help="seconds a cell may take (default: none)")
    ap.add_argument("--report-only", action="store_true", help="rewrite the report from OUT/cells.jsonl")
    ap.add_argument("--fresh", action="store_true", help="forget OUT/cells.jsonl and run every cell again")
    ap.add_argument("--json", action="store_true", help="last stdout line: the report as one JSON object")
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error("--episodes must be >= 1")
    if any(not 0 < f <= 1.0 for f in a.fixations):
        ap.error("fixations must be in (0, 1]")
    if a.address and a.backend != "ray":
        ap.error("--address needs --backend ray")
    if a.fresh and a.report_only:
        ap.error("--fresh and --report-only exclude each other")
    cells = grid(a.fixations, a.sensors, a.controllers, a.seeds, a.episodes)
    missing = missing_models(cells)
    if missing:
        print("sweep: shipped models missing:\n  " + "\n  ".join(missing), file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)
    bags = a.bags or os.path.join(ROOT, "bags", "sweep", os.path.basename(os.path.abspath(a.out)))
    command = " ".join(["python", "scripts/sweep.py"] + (argv if argv is not None else sys.argv[1:]))
    t0 = time.monotonic()
    store = ResultStore(a.out)
    if a.fresh and os.path.exists(store.path):
        os.remove(store.path)
    if a.report_only:
        done = store.load()
        records = [done[c.key] for c in cells if c.key in done]
    else:
        bar_cells = tqdm(total=len(cells), desc="cells", unit="cell", position=0)
        bar_steps = tqdm(desc="steps", unit="step", position=1)
        finished_steps = [0]

        def on_result(rec):
            finished_steps[0] += rec["steps"]
            bar_cells.update(1)
            bar_cells.set_postfix_str(f"{rec['key']}: {rec['mean_reward']:.1f}")

        def on_progress(running_steps):
            bar_steps.n = finished_steps[0] + running_steps
            bar_steps.refresh()

        done = store.load()
        bar_cells.update(sum(c.key in done for c in cells))
        try:
            records = run_sweep(cells, a.out, backend=a.backend, workers=a.workers, address=a.address,
                                bag_images=a.bag_images, timeout_s=a.timeout, bag_root=bags,
                                on_result=on_result, on_progress=on_progress)
        except KeyboardInterrupt:
            print(f"\nsweep: interrupted; finished cells are in {a.out}/cells.jsonl, rerun to resume",
                  file=sys.stderr)
            return 130
        finally:
            bar_cells.close()
            bar_steps.close()
    meta = {"command": command, "episodes": a.episodes, "seeds": a.seeds, "backend": a.backend,
            "wall_s": time.monotonic() - t0,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"}
    previous = os.path.join(a.out, "summary.json")
    if a.report_only and os.path.exists(previous):
        with open(previous) as f:
            meta = json.load(f)["meta"]  # the run's command, machine and wall time, not this rewrite
    rep = report(a.out, records, meta)
    for x in rep["cells"]:
        print(f"l0 {x['fixation']:.1f} {x['sensor']:>5} {x['controller']:>4}: mean reward {x['mean_reward']:6.1f}, "
              f"success {x['success_rate']:.2f}  (paper {x.get('paper_mean_reward', float('nan')):.1f}, "
              f"{x.get('paper_success_rate', float('nan')):.2f})", file=sys.stderr)
    for t in rep["trends"]:
        print(f"{t['controller']}: {t['trend']}: {'held' if t['held'] else 'did not hold'}", file=sys.stderr)
    if a.json:
        print(json.dumps({"out": a.out, **rep, "meta": meta}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
