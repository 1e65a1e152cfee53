#!/usr/bin/env python3
"""Candidate ARXHK pipelines over the cells: stable designs of 7 datasets in each (issue 31).

For every cell (--sensors x --fixations) and candidate (cartpole_control/arxhk_candidates.
CANDIDATES: the shipped OKID route, longer ARX memory, a shorter Hankel horizon, data held to
10 deg, their combinations, and Appendix B as written), --datasets random 20,000-sample
datasets of the cell's recorded bags are identified, an H-infinity controller is synthesized
with the observation's shipped weights, and checked for internal stability with the true ZOH
linearization. No episodes run. Written to --out: arxhk_candidates.md (the table) and .json
(every row). Rows are cached in --cache, so a killed run resumes. Without the bags it exits 2
naming the scripts/collect_sysid.py command that records them.

Example:
  python scripts/arxhk_candidates.py
  python scripts/arxhk_candidates.py --sensors true --fixations 1.0 0.8 --datasets 3
"""
from __future__ import annotations

import argparse
import json
import sys

SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS; the package is imported after parsing


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(SENSORS),
                    help="observations (default: all three)")
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7], help="l0 [m]")
    ap.add_argument("--datasets", type=int, default=7, help="random datasets per cell and candidate (default: 7)")
    ap.add_argument("--bags-root", default=None, help="collect_sysid.py's output (default: bags/sysid)")
    ap.add_argument("--out", default=None, help="where the report goes (default: reports/control)")
    ap.add_argument("--cache", default=None,
                    help="resumable rows (default: runs/control/arxhk_candidates.jsonl, not committed)")
    ap.add_argument("--json", action="store_true", help="print the rows as a JSON list as the last line")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.datasets < 1:
        ap.error("--datasets must be at least 1")
    from cartpole_control.studies.arxhk_candidates import CandidatesPlan, run_candidates
    from cartpole_control.sysid.cell_data import MissingData

    command = "python scripts/arxhk_candidates.py " + " ".join(sys.argv[1:] if argv is None else argv)
    given = {k: v for k, v in (("bags_root", a.bags_root), ("out", a.out), ("cache", a.cache)) if v is not None}
    plan = CandidatesPlan(a.sensors, a.fixations, a.datasets, command=command.strip(), **given)
    try:
        rows = run_candidates(plan)
    except MissingData as e:
        print(f"arxhk_candidates: {e}; nothing was written", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps([{k: v for k, v in r.items() if k != "key"} for r in rows]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
