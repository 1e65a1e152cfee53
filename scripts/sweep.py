#!/usr/bin/env python3
"""Evaluation sweep: fixation x observation x controller x seed, through the ROS graph.

Every cell runs the graph in lockstep (sim -> perception -> controller -> sim) with the shipped
perception model and controller, on its own ROS_DOMAIN_ID, is recorded to BAGS/<cell>/
(rosbag2 MCAP; BAGS defaults to bags/sweep/<name of OUT>/; camera images only with
--bag-images) and is scored from that bag (cartpole_sim/experiments/sweep.py). Finished cells are appended
to STORE/cells.jsonl as they finish (STORE defaults to runs/sweep/<name of OUT>/, outside the
committed reports): a crash or Ctrl-C loses no finished cell, and rerunning the same command
resumes. A stored cell is reused only if the code and the shipped files it ran with are the
same as now (its provenance); otherwise it runs again.

The report (written after the run, or alone with --report-only) in OUT:
  results.json  a list, one object per (fixation, sensor, controller), the seeds pooled:
                episodes, mean_reward, success_rate, p25, p50, p75, stderr, steps_per_s;
                H-infinity cells also the Theorem 1 bound and the controller's achieved
                ||T||inf (from its record); the paper's Tab. 1 numbers beside ours;
  summary.json  the run (command, machine, wall time) and the trend checks;
  tab1.md       Tab. 1 (mean reward, success rate) ours against the paper, and the trends;
  fig2.png      mean reward and success rate against l0, per observation and controller.

Backends: local (a process pool, --workers, default one cell per CPU) and ray (--backend ray;
--address auto joins a running Ray cluster, no address starts a local Ray instance). On Ray the
nodes need not share the driver's disk: each cell's bag travels back to BAGS, a node whose code
or shipped files differ from the driver's refuses its cells, a failing cell is retried twice and
then written to STORE/failed.jsonl (exit 1 after the other cells); docs/cluster.md.

The plant is the point mass; --pole-models uniform_rod (or both) runs the rod cells (their
shipped controllers and policies end in _rod; cells and trends are reported per plant).

Examples:
  python scripts/sweep.py --fixations 1.0 0.9 0.8 0.7 --sensors true --pole-models uniform_rod --out reports/plants/rod
  python scripts/sweep.py --fixations 0.9 --sensors depth --controllers sac hinf --episodes 20
  python scripts/sweep.py --sensors true --controllers sac --pole-models uniform_rod --sac-recipe paper --out reports/sac/paper_sweep
  python scripts/sweep.py --episodes 100 --out reports/sweep          # the paper's full grid
  python scripts/sweep.py --backend ray --address auto --out reports/sweep
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Copies of the package's names (test/test_scripts_cli.py checks them); the package is imported
# after parsing, so that --help needs no ROS.
CONTROLLERS = ("hinf", "sac", "mpc", "scheduled")  # cartpole_sim.cells.SWEEP_CONTROLLERS
FIXATIONS = (1.0, 0.9, 0.8, 0.7)  # cartpole_sim.cells.FIXATIONS
SAC_RECIPES = ("shipped", "paper")  # the keys of cartpole_sim.cells.SAC_RECIPES
SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS
POLE_MODELS = ("point_mass", "uniform_rod")  # cartpole_sim.plant.model.POLE_MODELS
BACKENDS = ("local", "ray")  # cartpole_sim.experiments.sweep.BACKENDS


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=list(FIXATIONS), metavar="L0",
                    help="fixation heights l0 in m, each in (0, 1] (default: the paper's 1.0 0.9 0.8 0.7)")
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(SENSORS),
                    help="what the controller sees: true z, or the CNN's estimate from a depth or RGB image")
    ap.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=["sac", "hinf"],
                    help="the controllers of each cell (default: the paper's two; mpc: the model-predictive "
                         "controller of scripts/design_mpc.py; scheduled: the gain-scheduled LQ controller on "
                         "the same model)")
    ap.add_argument("--sac-recipe", choices=tuple(SAC_RECIPES), default="shipped",
                    help="the SAC policies the sac cells run: shipped (README, SAC) or paper (Appendix F's "
                         "protocol: the z history alone, critics on it; scripts/train_sac.py --critic z "
                         "--actor-input raw --forces 0); named in the cell's key and the report")
    ap.add_argument("--pole-models", nargs="+", choices=POLE_MODELS, default=["point_mass"],
                    help="the plants (uniform_rod: the paper's PyBullet pole)")
    ap.add_argument("--episodes", type=int, default=100, help="episodes per cell and seed (paper: 100)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds of the initial states")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "sweep"), metavar="DIR",
                    help="where the report goes (table.md, results.json, figures; default reports/sweep)")
    ap.add_argument("--backend", choices=BACKENDS, default="local",
                    help="local: cells as process groups on this host; ray: cells as Ray tasks")
    ap.add_argument("--address", default=None, help="ray: a cluster address ('auto' joins a running one)")
    ap.add_argument("--workers", type=int, default=None, help="local: cells at once (default: CPUs)")
    ap.add_argument("--bags", default=None, metavar="DIR",
                    help="where the cells' bags go (default bags/sweep/<name of OUT>; bags/ is not committed)")
    ap.add_argument("--store", default=None, metavar="DIR",
                    help="where the finished cells are kept (cells.jsonl, what a rerun resumes from; "
                         "default runs/sweep/<name of OUT>; runs/ is not committed)")
    ap.add_argument("--bag-images", action="store_true", help="also record the camera images")
    ap.add_argument("--timeout", type=float, default=None, help="seconds a cell may take (default: none)")
    ap.add_argument("--report-only", action="store_true", help="rewrite the report from STORE/cells.jsonl")
    ap.add_argument("--fresh", action="store_true", help="forget STORE/cells.jsonl and run every cell again")
    ap.add_argument("--json", action="store_true", help="last stdout line: the report as one JSON object")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error("--episodes must be >= 1")
    if any(not 0 < f <= 1.0 for f in a.fixations):
        ap.error("fixations must be in (0, 1]")
    if a.address and a.backend != "ray":
        ap.error("--address needs --backend ray")
    if a.fresh and a.report_only:
        ap.error("--fresh and --report-only exclude each other")
    from cartpole_sim.experiments.sweep import SweepFailed, SweepOptions, grid
    from cartpole_sim.experiments.sweep_report import missing_models, run_and_report

    cells = grid(a.fixations, a.sensors, a.controllers, a.seeds, a.episodes, a.pole_models, a.sac_recipe)
    missing = missing_models(cells)
    if missing:
        print("sweep: shipped models missing:\n  " + "\n  ".join(missing), file=sys.stderr)
        return 2
    name = os.path.basename(os.path.abspath(a.out))
    bags = a.bags or os.path.join(ROOT, "bags", "sweep", name)
    store = a.store or os.path.join(ROOT, "runs", "sweep", name)
    command = " ".join(["python", "scripts/sweep.py"] + (argv if argv is not None else sys.argv[1:]))
    try:
        options = SweepOptions(a.backend, a.workers, a.address, a.bag_images, a.timeout)
        rep = run_and_report(cells, a.out, bags, command, options, a.fresh, a.report_only, store)
    except FileNotFoundError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 2
    except SweepFailed as e:
        print(f"sweep: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\nsweep: interrupted; finished cells are in {store}/cells.jsonl, rerun to resume", file=sys.stderr)
        return 130
    for x in rep["cells"]:
        paper = (f"(paper {x['paper_mean_reward']:.1f}, {x['paper_success_rate']:.2f})"
                 if "paper_mean_reward" in x else "(not in the paper)")
        print(f"l0 {x['fixation']:.1f} {x['sensor']:>5} {x['series']:>4} {x['pole_model']}: mean reward "
              f"{x['mean_reward']:6.1f}, success {x['success_rate']:.2f}  {paper}", file=sys.stderr)
    for t in rep["trends"]:
        print(f"{t['controller']} ({t['pole_model']}): {t['trend']}: {'held' if t['held'] else 'did not hold'}",
              file=sys.stderr)
    if a.json:
        print(json.dumps({"out": a.out, **rep}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
