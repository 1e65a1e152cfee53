#!/usr/bin/env python3
"""Tables and learning curves of the SAC policies, from what train_sac.py wrote beside them.

Reads every cartpole_control/policies/sac_*.json (and its _episodes.csv), and the ablation
runs in reports/sac_ablation/ if present, and writes to --out (default reports/sac/):
  sac.md      one row per shipped cell: env steps, wall time, early stop, evaluation (20
              deterministic episodes, unseen seed), the paper's Tab. 1 RL numbers; then the
              ablation rows with the mean training reward per 5,000-step block
  curves.png  running mean (20 episodes) of the training reward against env steps per cell,
              as the paper's Fig. 5
Nothing is trained or evaluated here. With --json the last stdout line is the list of rows.
The logic is cartpole_control/sac_report.py.

Example:
  python scripts/sac_report.py
"""
from __future__ import annotations

import argparse
import json
import sys

from cartpole_control.sac import POLICY_DIR
from cartpole_control.sac_report import ABLATION_DIR, REPORT_DIR, MissingPolicies, write_report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=REPORT_DIR)
    ap.add_argument("--ablation-dir", default=ABLATION_DIR)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    try:
        lines, rows = write_report(a.out, POLICY_DIR, a.ablation_dir)
    except MissingPolicies as e:
        print(e, file=sys.stderr)
        return 2
    print("\n".join(lines))
    if a.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
