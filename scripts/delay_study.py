#!/usr/bin/env python3
"""Delay as a second limit (issue 34, item 3): the bound, and reward against delay.

A pipeline d control periods late (the force at frame k answers frame k - d; the controller
node's `delay` parameter, run_graph.py --delay). Writes OUT/delay.json, delay.md and delay.png:
the sampled bound |p|^(1 + d) x Theorem 1 beside the paper's Theorem 1 and what H-infinity
synthesis reaches on the delayed linearization; per cell and d, the shipped SAC policy, the
shipped H-infinity controller and one synthesized with the delay in its model (closed with the
delayed true linearization, and run in-process: mean reward, success); and a few cells through
the ROS graph with the node's parameter (--graph-episodes). The study is
cartpole_control/studies/delay_study.py; the graph check cartpole_sim/experiments/delay_graph.py.

Examples:
  python scripts/delay_study.py                                   # every cell, d = 0 1 2 3 5
  python scripts/delay_study.py --episodes 30 --image-episodes 10 # as reports/limits/delay.md
  python scripts/delay_study.py --cells true:0.8 --delays 0 2 --episodes 10 --graph-episodes 0
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys

from cartpole_sim.cells import sensor_l0_arg  # light: no ROS, torch or pybullet before --help

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=sensor_l0_arg, nargs="+", default=None, metavar="SENSOR:L0",
                    help="cells (default: true z at l0 1.0 0.9 0.8 0.7 and depth at 1.0)")
    ap.add_argument("--delays", type=int, nargs="+", default=None, help="delays [periods] (default 0 1 2 3 5)")
    ap.add_argument("--episodes", type=int, default=40, help="in-process episodes per (cell, d, controller)")
    ap.add_argument("--choice-episodes", type=int, default=20,
                    help="episodes scoring each epsilon of the delay-aware H-infinity synthesis (default 20)")
    ap.add_argument("--image-episodes", type=int, default=None, metavar="N",
                    help="image cells (a CNN on every rendered frame: about 10x the cost of a true-z step): N "
                         "episodes per row and N // 2 (at least 2) per epsilon choice (default: as true z)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the episodes' initial states")
    ap.add_argument("--graph-episodes", type=int, default=20,
                    help="episodes of each graph check (delay_graph.PICKS; 0: skip)")
    ap.add_argument("--store", default=os.path.join(ROOT, "runs", "delay"),
                    help="where each cell's rows are kept as they are done (a rerun reuses them) and the graph "
                         "check's controller files go (default runs/delay)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "limits"), help="where the report goes")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.image_episodes is not None and a.image_episodes < 2:
        ap.error("--image-episodes must be >= 2")
    if a.episodes < 2 or a.graph_episodes < 0 or a.choice_episodes < 1:
        ap.error("--episodes must be >= 2, --choice-episodes >= 1 and --graph-episodes >= 0")
    if a.delays and min(a.delays) < 0:
        ap.error("--delays must be >= 0")
    from tqdm import tqdm

    from cartpole_control.studies import delay_study as ds
    from cartpole_sim.experiments.delay_graph import graph_rows

    cells = a.cells or list(ds.CELLS)
    delays = tuple(a.delays or ds.DELAYS)
    command = "python scripts/delay_study.py " + " ".join(shlex.quote(x) for x in (argv or sys.argv[1:]))
    bounds = ds.bound_rows(sorted({l0 for _, l0 in cells}, reverse=True), delays)
    rows = []
    total = sum(3 + bool(d and ds.retrained_policy(s, l0, d)) for s, l0 in cells for d in delays)
    with tqdm(total=total, desc="delay study", unit="row") as bar:
        for sensor, l0 in cells:
            image = sensor != "true" and a.image_episodes
            rows += ds.cached_cell_rows(a.store, sensor, l0, delays, a.image_episodes if image else a.episodes,
                                         a.seed, progress=bar,
                                         choice_episodes=max(2, a.image_episodes // 2) if image else a.choice_episodes)
    graph = graph_rows(a.store, a.graph_episodes, a.seed) if a.graph_episodes else []
    ds.write_report(bounds, rows, graph, a.out, command.strip())
    print(f"wrote {os.path.join(a.out, 'delay.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
