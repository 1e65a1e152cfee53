#!/usr/bin/env python3
"""Why ARXHK + H-infinity fails on this plant: the shipped pipeline changed one thing at a time.

Per cell (true z or a CNN's z at l0) and change (cartpole_control/arxhk_study.CHANGES: the
ARXHK variant, p, n, the Hankel horizon, data scaling, ridge, the amount of data, the stopping
rule, the weights, and two diagnostics), --datasets random 20,000-sample datasets of the cell's
recorded bags are identified, an H-infinity controller is synthesized on each and checked with
the true ZOH linearization, and scored in-process with the cell's perception. Written to --out:
arxhk_study.md (the table, and the conclusion kept in arxhk_study_conclusion.md beside it),
arxhk_study.json (every row) and arxhk_study.png. Every row is cached in --cache as it is made
(keyed on the code, the bags' data and the CNN), so a killed run resumes. Without the bags it
exits 2 naming the scripts/collect_sysid.py command that records them.

Example:
  python scripts/collect_sysid.py --fixations 1.0 0.8 --sensors true --episodes 1500
  python scripts/collect_sysid.py --fixations 1.0 --sensors depth --episodes 650 --part-episodes 325
  python scripts/arxhk_study.py --cells true:1.0 true:0.8 depth:1.0
"""
from __future__ import annotations

import argparse
import json
import sys

from cartpole_sim.cells import sensor_l0_arg  # light: no ROS, torch or pybullet before --help


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=sensor_l0_arg, nargs="+", default=None,
                    help="<sensor>:<l0> cells (default: true:1.0 true:0.8 depth:1.0)")
    ap.add_argument("--datasets", type=int, default=3, help="random datasets per cell and change (default: 3)")
    ap.add_argument("--episodes", type=int, default=10,
                    help="in-process episodes per design, seed 12345 (default: 10)")
    ap.add_argument("--bags-root", default=None, help="collect_sysid.py's output (default: bags/sysid)")
    ap.add_argument("--out", default=None, help="where the report goes (default: reports/control)")
    ap.add_argument("--cache", default=None,
                    help="resumable rows (default: runs/control/arxhk_study.jsonl, not committed)")
    ap.add_argument("--json", action="store_true", help="print the rows as a JSON list as the last line")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.datasets < 1 or a.episodes < 1:
        ap.error("--datasets and --episodes must be at least 1")
    import torch

    from cartpole_control.studies.arxhk_study import StudyPlan, run_study
    from cartpole_control.sysid.cell_data import MissingData

    torch.set_num_threads(1)  # the CNNs at batch 1: more threads only contend
    command = "python scripts/arxhk_study.py " + " ".join(sys.argv[1:] if argv is None else argv)
    given = {k: v for k, v in (("cells", a.cells), ("bags_root", a.bags_root), ("out", a.out), ("cache", a.cache))
             if v is not None}
    plan = StudyPlan(datasets=a.datasets, episodes=a.episodes, command=command.strip(), **given)
    try:
        rows = run_study(plan)
    except MissingData as e:
        print(f"arxhk_study: {e}; nothing was written", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps([{k: v for k, v in r.items() if k != "key"} for r in rows]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
