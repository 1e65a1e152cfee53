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
The logic is cartpole_control/studies/sac_report.py.

Example:
  python scripts/sac_report.py
"""
from __future__ import annotations

import argparse
import json
import os
import sys

# Copies of the package's paths (test/test_scripts_cli.py checks them); the package is imported
# after parsing, so that --help needs no SciPy.
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
POLICY_DIR = os.path.join(ROOT, "cartpole_control", "policies")  # cartpole_control.sac.policy.POLICY_DIR
REPORT_DIR = os.path.join(ROOT, "reports", "sac")  # cartpole_control.studies.sac_report.REPORT_DIR
ABLATION_DIR = os.path.join(ROOT, "reports", "sac_ablation")  # cartpole_control.studies.sac_report.ABLATION_DIR


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=REPORT_DIR, help="where sac.md and curves.png go (default: reports/sac)")
    ap.add_argument("--ablation-dir", default=ABLATION_DIR,
                    help="the ablation runs whose rows the report adds, if present (default: reports/sac_ablation)")
    ap.add_argument("--json", action="store_true", help="print the rows as a JSON list as the last stdout line")
    return ap


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    from cartpole_control.studies.sac_report import MissingPolicies, write_report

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
