#!/usr/bin/env python3
"""Fig. 4 by the paper's protocol: reward and max stabilized angle against the identification
budget, ARXHK beside N4SID, per observation (issue 31, item 4).

Per cell (--sensors x --fixations), budget (100 ... 20,000 samples, Appendix E) and method,
--datasets random datasets of the cell's own perceived z (bags/sysid) are identified (ARXHK
with the ARX order scripts/paper_protocol.py chose per observation, read from
reports/control/paper_protocol.json; N4SID as shipped), closed by H-infinity with the paper's
weights and evaluated in-process with the real renderer and CNN: mean reward over --trials
episodes and the max stabilized angle. Written to --out: paper_fig4.png, .json and .md (with
the issue's target checked). Points are cached in runs/paper_protocol/fig4.jsonl: a killed run
resumes. Without the bags it exits 2 naming the command that records them.

Example:
  python scripts/paper_fig4.py                                   # all three observations, l0 1.0 and 0.9
  python scripts/paper_fig4.py --sensors true --fixations 1.0 --datasets 3 --trials 5
"""
from __future__ import annotations

import argparse
import sys

SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS; the package is imported after parsing
BUDGETS = (100, 1000, 5000, 10000, 15000, 20000)  # cartpole_sim.experiments.paper_fig4.BUDGETS (Appendix E)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(SENSORS), help="observations (default: all)")
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9], help="l0 [m] (default: 1.0 0.9)")
    ap.add_argument("--budgets", type=int, nargs="+", default=list(BUDGETS),
                    help="identification samples (default: Appendix E's 100 ... 20,000)")
    ap.add_argument("--datasets", type=int, default=7, help="random datasets a point (Appendix E: 7)")
    ap.add_argument("--trials", type=int, default=20, help="episodes a design is scored on (default: 20)")
    ap.add_argument("--out", default=None, help="where the report goes (default: reports/control)")
    ap.add_argument("--cache", default=None, help="resumable points (default: runs/paper_protocol/fig4.jsonl)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.datasets < 1 or a.trials < 1 or any(b < 1 for b in a.budgets):
        ap.error("--datasets, --trials and every budget must be at least 1")
    from cartpole_control.sysid.cell_data import MissingData
    from cartpole_sim.experiments.paper_fig4 import Fig4Plan, run_fig4

    command = "python scripts/paper_fig4.py " + " ".join(sys.argv[1:] if argv is None else argv)
    given = {k: v for k, v in (("out", a.out), ("cache", a.cache)) if v is not None}
    plan = Fig4Plan(a.sensors, a.fixations, a.budgets, a.datasets, a.trials, command=command.strip(), **given)
    try:
        run_fig4(plan)
    except (MissingData, FileNotFoundError) as e:
        print(f"paper_fig4: {e}; nothing was written", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
