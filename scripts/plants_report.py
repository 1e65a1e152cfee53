#!/usr/bin/env python3
"""The uniform rod (the paper's simulated pole) beside the point mass (its theory), against Tab. 1.

Reads the point-mass sweep (--point-mass, default reports/sweep/results.json) and the rod sweep
(--rod, default reports/plants/rod/results.json; with --run rewritten from every rod cell
stored in runs/sweep/plants_rod/cells.jsonl) and writes OUT/plants.md, plants.json and
plants.png (cartpole_sim/experiments/plant_comparison.py): per cell the paper's, the rod's and the
point mass's mean reward and success, each plant's Theorem 1 bound and the shipped H-infinity
controller's ||T||inf, and the paper's trends per plant. With --run, the rod sweep's missing
cells run first (100 episodes each through the graph, resumable; its shipped controllers and
policies are the *_rod files), so one command regenerates everything:

  python scripts/plants_report.py --run --perception-episodes 5

The rod's controllers and policies come from the same scripts with --pole-model uniform_rod:
  python scripts/collect_sysid.py --fixations 1.0 0.9 0.8 0.7 --sensors true --episodes 1500 --pole-model uniform_rod
  python scripts/synthesize.py --fixations 1.0 0.9 0.8 0.7 --sensors true --methods arxhk fullstate n4sid \\
      --datasets 7 --epsilon auto --pole-model uniform_rod
  python scripts/train_sac.py --fixations 1.0 0.9 0.8 0.7 --sensors true --pole-model uniform_rod
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# copies of cartpole_sim.cells.CONTROLLERS, FIXATIONS and SENSORS (test/test_scripts_cli.py checks
# them); the package is imported after parsing, so that --help needs neither ROS nor python-control
CONTROLLERS = ("hinf", "sac")
FIXATIONS = (1.0, 0.9, 0.8, 0.7)
SENSORS = ("true", "depth", "rgb")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--point-mass", default=os.path.join("reports", "sweep", "results.json"),
                    help="the point-mass sweep's results.json (scripts/sweep.py --out reports/sweep)")
    ap.add_argument("--rod", default=os.path.join("reports", "plants", "rod", "results.json"),
                    help="the rod sweep's results.json")
    ap.add_argument("--out", default=os.path.join("reports", "plants"),
                    help="where plants.md, plants.json and plants.png go (default: reports/plants)")
    ap.add_argument("--run", action="store_true", help="run the rod sweep's missing cells first")
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=["true", "depth"],
                    help="--run: the rod sweep's observations")
    ap.add_argument("--fixations", type=float, nargs="+", default=list(FIXATIONS),
                    help="--run and --perception-episodes: l0 [m] (default: the paper's 1.0 0.9 0.8 0.7)")
    ap.add_argument("--episodes", type=int, default=100, help="--run: episodes per rod cell (default: 100)")
    ap.add_argument("--workers", type=int, default=None, help="--run: cells at once (default: CPUs)")
    ap.add_argument("--store", default=None, metavar="DIR",
                    help="--run: where the rod cells are kept (default runs/sweep/plants_rod)")
    ap.add_argument("--perception-episodes", type=int, default=0,
                    help="also measure the depth CNN's error along this many balancing episodes of each "
                         "plant and l0 (0: keep the figures of an earlier plants.json)")
    return ap


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    from cartpole_sim.experiments.plant_comparison import perception_error_by_plant, write_report
    from cartpole_sim.experiments.sweep import SweepOptions, grid
    from cartpole_sim.experiments.sweep_report import missing_models, run_and_report

    rod_out = os.path.dirname(a.rod)
    store = a.store or os.path.join(ROOT, "runs", "sweep", "plants_rod")
    command = " ".join(["python", "scripts/plants_report.py"] + (argv if argv is not None else sys.argv[1:]))
    if a.run:
        cells = grid(a.fixations, a.sensors, list(CONTROLLERS), [0], a.episodes, ("uniform_rod",))
        missing = missing_models(cells)
        if missing:
            print("plants_report: shipped rod files missing:\n  " + "\n  ".join(missing), file=sys.stderr)
            return 2
        try:
            run_and_report(cells, rod_out, os.path.join(ROOT, "bags", "sweep", "plants_rod"), command,
                           SweepOptions(workers=a.workers), store_dir=store)
            # the rod sweep's report over every stored rod cell, whichever run made it
            every = grid(a.fixations, list(SENSORS), list(CONTROLLERS), [0], a.episodes, ("uniform_rod",))
            run_and_report(every, rod_out, "", command, report_only=True, store_dir=store)
        except KeyboardInterrupt:
            print(f"\nplants_report: interrupted; finished cells are in {store}/cells.jsonl, rerun to resume",
                  file=sys.stderr)
            return 130
    perception = (perception_error_by_plant(a.fixations, "depth", a.perception_episodes)
                  if a.perception_episodes > 0 else None)
    try:
        rep = write_report(a.out, a.point_mass, a.rod, perception)
    except FileNotFoundError as e:
        print(f"plants_report: {e}", file=sys.stderr)
        return 2
    print(open(os.path.join(a.out, "plants.md")).read(), file=sys.stderr)
    print(json.dumps({"out": a.out, "rows": len(rep["rows"])}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
