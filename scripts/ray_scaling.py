#!/usr/bin/env python3
"""Ray backend scaling on this host: cells per hour on 1, 2 and 3 Ray worker nodes (a
ray.cluster_utils.Cluster, each node 1 CPU and its own scratch directory, bags shipped back)
against the local backend with one worker, the ray backend's overhead per cell, and an
extrapolation to 100 machines (cartpole_sim/experiments/ray_scaling.py, issue 36).

Writes OUT/scaling.json, scaling.md and scaling.png. Takes a few minutes on 2 cores; run it on an
otherwise idle machine (it measures wall time).

Example:
  python scripts/ray_scaling.py                       # 6 cells of 10 episodes, 1-3 nodes
  python scripts/ray_scaling.py --cells 4 --episodes 5 --nodes 1 2
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--nodes", type=int, nargs="+", default=[1, 2, 3], help="worker-node counts to measure")
    ap.add_argument("--cells", type=int, default=6, help="true-z H-infinity cells (seeds 0..N-1) per run")
    ap.add_argument("--episodes", type=int, default=10, help="episodes per cell")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "ray"), help="where the report goes")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.cells < 1 or a.episodes < 1 or any(k < 1 for k in a.nodes):
        ap.error("--cells, --episodes and --nodes must be >= 1")
    from cartpole_sim.experiments.ray_scaling import measure, write_report

    fig = measure(a.nodes, a.cells, a.episodes, log=lambda m: print(m, file=sys.stderr))
    write_report(fig, a.out)
    print(f"ray scaling: overhead {fig['overhead_s_per_cell']:.2f} s a cell; report in {a.out}/scaling.md",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
