#!/usr/bin/env python3
"""Theorem 1 lower bound on ||T||_inf for the cartpole's force-to-z map, per fixation height.

For each l0, pole model and discretization (the paper's Euler, and the exact zero-order
hold that the sim and every sampled controller face), prints the discrete poles and zeros and
the bound any stabilizing controller must respect. With --json the last line is a JSON list of
{fixation, pole_model, discretization, poles, zeros, bound} (complex numbers as [re, im]).

Examples:
  python scripts/limits.py
  python scripts/limits.py --fixations 1.0 0.9 0.8 0.7 0.6 0.5 --pole-models point_mass uniform_rod
  python scripts/limits.py --json
"""
from __future__ import annotations

import argparse
import json
import sys

# Copies of the package's constants (test/test_scripts_cli.py checks them); the package is imported
# after parsing, so that --help needs no python-control.
DISCRETIZATIONS = ("euler", "zoh")  # cartpole_control.synthesis.limits.DISCRETIZATIONS
POLE_MODELS = ("point_mass", "uniform_rod")  # cartpole_sim.plant.model.POLE_MODELS


def fmt(values) -> str:
    out = []
    for v in values:
        out.append(f"{v[0]:.4f}{v[1]:+.4f}j" if isinstance(v, list) else f"{v:.4f}")
    return "[" + ", ".join(out) + "]"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3],
                    help="l0 [m], each in (0, 1] (default: 1.0 down to 0.3 in steps of 0.1)")
    ap.add_argument("--pole-models", nargs="+", choices=POLE_MODELS, default=["point_mass"],
                    help="the plants: point_mass (the paper's theory) and/or uniform_rod (its PyBullet pole) "
                         "(default: point_mass)")
    ap.add_argument("--discretizations", nargs="+", choices=DISCRETIZATIONS, default=list(DISCRETIZATIONS),
                    help="euler (the paper's) and/or zoh (the exact zero-order hold) (default: both)")
    ap.add_argument("--json", action="store_true", help="end with one JSON line")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    bad = [f for f in a.fixations if not 0 < f <= 1.0]
    if bad:
        ap.error(f"fixations must be in (0, 1], got {bad}")
    from cartpole_control.synthesis.limits import limits_table

    rows = limits_table(a.fixations, a.pole_models, a.discretizations)
    print(f"{'l0':>5}  {'pole':<11} {'disc':<5} {'bound':>8}  poles / zeros")
    for r in rows:
        print(f"{r['fixation']:>5.2f}  {r['pole_model']:<11} {r['discretization']:<5} {r['bound']:>8.3f}  "
              f"{fmt(r['poles'])} / {fmt(r['zeros'])}")
    if a.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
