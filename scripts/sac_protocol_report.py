#!/usr/bin/env python3
"""SAC by the paper's protocol and the ladder of departures: reports/sac/paper_protocol.{json,md} (issue 39).

Reads what the runs wrote: each rung's policy metadata (cartpole_control/policies/*.json, from
scripts/train_sac.py; the rungs and their flags are in cartpole_control/sac/protocol.py) and
the results.json of sweeps run with --sac-recipe paper (100 graph episodes per policy), and the
runs on the paper's code's actuator and with its model selection (train_sac.py --force-duty 0.2,
--select-best K). Trains nothing; runs only the zero-force floor (20 in-process episodes).

  # train a cell by the paper's protocol (resumable; long runs belong in the background)
  python scripts/train_sac.py --fixations 1.0 --sensors true --pole-model uniform_rod \\
      --critic z --actor-input raw --forces 0 --batch-size 64 --steps 100000
  # run the paper's policies through the graph, then the report
  python scripts/sweep.py --sensors true --controllers sac --pole-models uniform_rod point_mass \\
      --sac-recipe paper --out reports/sac/paper_sweep
  python scripts/sac_protocol_report.py --sweeps reports/sac/paper_sweep/results.json
"""
from __future__ import annotations

import argparse
import os
import sys


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweeps", nargs="*", default=[], help="results.json of --sac-recipe paper sweeps")
    ap.add_argument("--out", default=None, help="where the report goes (default: reports/sac)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    missing = [p for p in a.sweeps if not os.path.exists(p)]
    if missing:
        ap.error(f"no such sweep results: {', '.join(missing)}")
    from cartpole_control.sac.protocol import write_report

    command = "python scripts/sac_protocol_report.py " + " ".join(sys.argv[1:] if argv is None else argv)
    kw = {"out": a.out} if a.out else {}
    print(write_report(sweeps=a.sweeps, command=command.strip(), **kw))
    return 0


if __name__ == "__main__":
    sys.exit(main())
