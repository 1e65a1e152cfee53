#!/usr/bin/env python3
"""SAC's local loop against the Theorem 1 bound, beside H-infinity (issue 34, items 1-2).

Every shipped SAC policy (cartpole_control/policies/, both plants) is linearized at the upright
equilibrium by autograd and closed with the sim's ZOH linearization; the cell's best shipped
H-infinity controller likewise. For each: stability, ||T||inf, ||S||inf, the bound, gain margins
(down and up), phase margin, delay margin [periods] and the unstable closed-loop modes. Then a
long-horizon check in-process on true z (episodes of 3,000 steps instead of 500): the policy,
its linearization run as a controller of its own, and H-infinity. Writes OUT/limits.json,
limits.md and limits.png (cartpole_control/studies/local_loops.py).

Example:
  python scripts/local_loops.py                       # every shipped cell, 20 long episodes each
  python scripts/local_loops.py --long-episodes 0     # the loops only (about 2 minutes)
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--long-episodes", type=int, default=20,
                    help="episodes of the long-horizon check per true-z cell and controller (0: skip it)")
    ap.add_argument("--long-steps", type=int, default=3000, help="steps a long-horizon episode may last")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "limits"), help="where the report goes")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.long_episodes < 0 or a.long_steps < 500:
        ap.error("--long-episodes must be >= 0 and --long-steps >= 500")
    from tqdm import tqdm

    from cartpole_control.studies.local_loops import long_horizon, loop_rows, shipped_cells, write_report

    command = " ".join(["python", "scripts/local_loops.py"] + (argv if argv is not None else sys.argv[1:]))
    rows = loop_rows(tqdm(shipped_cells(), desc="local loops", unit="cell"))
    long = []
    if a.long_episodes:
        with tqdm(total=12, desc="long horizon", unit="controller") as bar:
            long = long_horizon(episodes=a.long_episodes, steps=a.long_steps, progress=lambda: bar.update(1))
    write_report(rows, long, a.out, command)
    print(f"local loops: report in {a.out}/limits.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
