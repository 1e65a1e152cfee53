#!/usr/bin/env python3
"""SAC's local loop against the Theorem 1 bound, beside H-infinity (issue 34, items 1-2).

Every shipped SAC policy (cartpole_control/policies/, both plants) is linearized at the upright
equilibrium by autograd and closed with the sim's ZOH linearization; the cell's best shipped
H-infinity controller likewise. For each: stability, ||T||inf, ||S||inf, the bound, gain margins
(down and up), phase margin, delay margin [periods] and the unstable closed-loop modes. Then a
long-horizon check in-process on true z (episodes of 3,000 steps instead of 500): the policy,
its linearization run as a controller of its own, and H-infinity; and the same linearizations
through the ROS graph (--graph-episodes, run by the H-infinity node as controller files, stored
in --store); and every stable loop identified from a bag of its controller run
through the graph with a small probe on the force (--data-episodes). Writes OUT/limits.json, limits.md and limits.png
(cartpole_control/studies/local_loops.py, cartpole_sim/experiments/local_loops_graph.py).

Example:
  python scripts/local_loops.py                       # every shipped cell, 20 long episodes each
  python scripts/local_loops.py --long-episodes 0     # the loops only (about 2 minutes)
  python scripts/local_loops.py --taps-ablation       # the data check against the FIR's length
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
    ap.add_argument("--graph-episodes", type=int, default=20,
                    help="episodes of each linearized true-z policy through the ROS graph (0: skip)")
    ap.add_argument("--data-episodes", type=int, default=20,
                    help="episodes of each stable loop run through the graph with a probe, to "
                         "identify its ||T||inf from the bag (0: skip)")
    ap.add_argument("--taps-ablation", action="store_true",
                    help="only the data check against the FIR's length (200, 300, 450 taps) on the probed bags "
                         "already in --store, into OUT/fir_taps.md; runs no graph")
    ap.add_argument("--store", default=os.path.join(ROOT, "runs", "limits"),
                    help="where the graph runs and the linearized controller files are kept (default runs/limits)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "limits"), help="where the report goes")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.long_episodes < 0 or a.long_steps < 500 or a.graph_episodes < 0 or a.data_episodes < 0:
        ap.error("--long-episodes, --graph-episodes and --data-episodes must be >= 0 and --long-steps >= 500")
    if a.taps_ablation:
        from cartpole_sim.experiments.local_loops_graph import taps_ablation

        rows = taps_ablation(a.out, a.store)
        print(f"local loops: the FIR-length ablation of {len(rows)} loops in {a.out}/fir_taps.md", file=sys.stderr)
        return 0
    from tqdm import tqdm

    from cartpole_control.studies.local_loops import shipped_cells
    from cartpole_sim.experiments.local_loops_graph import run_study

    command = " ".join(["python", "scripts/local_loops.py"] + (argv if argv is not None else sys.argv[1:]))
    with tqdm(total=12 if a.long_episodes else 0, desc="long horizon", unit="controller") as bar:
        run_study(a.out, command, a.long_episodes, a.long_steps, a.graph_episodes, a.store,
                  cells=tqdm(shipped_cells(), desc="local loops", unit="cell"), progress=lambda: bar.update(1),
                  data_episodes=a.data_episodes)
    print(f"local loops: report in {a.out}/limits.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
