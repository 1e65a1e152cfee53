#!/usr/bin/env python3
"""Tab. 2's full-state column, explained: H-infinity designs on the exact plant in four state bases.

Appendix C's weights (a unit disturbance on every state coordinate, r = [x; eps u]) depend on the
basis the model is written in. For each l0 this designs on the exact ZOH linearization (no
identification error) in the physical basis (h, h', theta, theta') and in python-control's modal,
observable and reachable forms, with the true-z weights and the image weights of
controllers/epsilon.json, and bisects each controller's maximum stabilized initial angle on
true z in the sim (as Tab. 2 does). Tab. 2's true-z angles of the identified full-state and N4SID
models (reports/control/results.json) are printed beside them.

Writes OUT/basis.md and OUT/basis.json (default OUT: reports/control). About 2 minutes for four
fixations on one core.

Examples:
  python scripts/basis_study.py
  python scripts/basis_study.py --fixations 1.0 --iterations 6 --out /tmp/basis
"""
from __future__ import annotations

import argparse
import json
import os
import sys

# cartpole_control.studies.basis_study.BASES (test/test_scripts_cli.py checks the copy); the package is
# imported after parsing, so that --help needs neither python-control nor torch
BASES = ("physical", "modal", "observable", "reachable")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7],
                    help="l0 [m], each in (0, 1] (default: 1.0 0.9 0.8 0.7)")
    ap.add_argument("--bases", nargs="+", choices=BASES, default=list(BASES),
                    help="the state bases to design in: physical (h, h', theta, theta') or python-control's "
                         "modal, observable and reachable forms (default: all four)")
    ap.add_argument("--iterations", type=int, default=10, help="bisection steps on [0, 15 deg] (Tab. 2: 10)")
    ap.add_argument("--out", default="reports/control",
                    help="where basis.md and basis.json go; Tab. 2's angles are read from its results.json "
                         "(default: reports/control)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if any(not 0 < f <= 1.0 for f in a.fixations):
        ap.error("fixations must be in (0, 1]")
    if a.iterations < 1:
        ap.error("--iterations must be >= 1")
    from cartpole_control.studies.basis_study import basis_document, basis_rows, tab2_angles
    from cartpole_control.synthesis.weight_selection import chosen_weights

    eps, nu = chosen_weights()
    weights = {"true z": (eps["true"], nu["true"]), "images": (eps["depth"], nu["depth"])}
    if (eps["rgb"], nu["rgb"]) != weights["images"]:
        weights["RGB"] = (eps["rgb"], nu["rgb"])
    rows = basis_rows(a.fixations, weights, a.bases, a.iterations)
    results = os.path.join(a.out, "results.json")
    references = {}
    if os.path.exists(results):
        with open(results) as f:
            references = tab2_angles(json.load(f))
    command = " ".join(["python", "scripts/basis_study.py"] + (argv if argv is not None else sys.argv[1:]))
    os.makedirs(a.out, exist_ok=True)
    doc = basis_document(rows, references, command)
    with open(os.path.join(a.out, "basis.md"), "w") as f:
        f.write(doc)
    with open(os.path.join(a.out, "basis.json"), "w") as f:
        json.dump({"command": command, "weights": weights, "rows": rows, "tab2_true_z": references}, f, indent=1)
    print(doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
