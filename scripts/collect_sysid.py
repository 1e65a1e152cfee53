#!/usr/bin/env python3
"""Record system-identification data: the graph in lockstep under the excitation of Sec. 3.2.

Every frame is answered with u ~ U[-10, 10] N i.i.d. (cartpole_control/nodes/excitation_node.py);
episodes start from ||x(0)||_inf <= 0.05 and run until |h| > 0.6 m, |theta| > 15 deg or 500
steps. Each cell (fixation l0, sensor) is recorded as parts of --part-episodes episodes,
OUT/<sensor>_l0_<l0>/part_<k>/ (rosbag2 MCAP with z, u and the full state), each with its own
seed, so an interrupted collection loses at most the part in flight and a rerun resumes.
The paper collected 3,000 runs per setting. The last stdout line is a JSON list of cells.

Examples:
  python scripts/collect_sysid.py --fixations 1.0 --sensors true --episodes 3000
  python scripts/collect_sysid.py --fixations 1.0 0.9 0.8 0.7 --sensors depth rgb --episodes 1000
  python scripts/collect_sysid.py --fixations 1.0 0.9 0.8 0.7 --sensors true --episodes 1500 --pole-model uniform_rod
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# copies of cartpole_sim.cells.SENSORS and cartpole_sim.plant.model.POLE_MODELS (test/test_scripts_cli.py
# checks them); the package is imported after parsing, so that --help needs no ROS
SENSORS = ("true", "depth", "rgb")
POLE_MODELS = ("point_mass", "uniform_rod")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    # cartpole_sim.cells.add_cell_arguments(ap), with help (test/test_scripts_cli.py checks they agree)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0], help="l0 [m]")
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=["true"],
                    help="the cells' observations: true z, or the shipped CNN's estimate from a depth or RGB "
                         "image (default: true)")
    ap.add_argument("--episodes", type=int, default=3000, help="runs per cell (paper: 3,000)")
    ap.add_argument("--part-episodes", type=int, default=250, help="episodes per recorded part")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default="point_mass",
                    help="the simulated pole (uniform_rod: the paper's PyBullet plant); rod cells are "
                         "recorded to OUT/<sensor>_l0_<l0>_rod/")
    ap.add_argument("--seed", type=int, default=0,
                    help="seed of the recordings: part k of a cell runs from seed * 100003 + k (default: 0)")
    ap.add_argument("--out", default=os.path.join(ROOT, "bags", "sysid"),
                    help="where the cells are recorded, OUT/<sensor>_l0_<l0>/part_<k>/ (default: bags/sysid)")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS_DOMAIN_ID of the graphs (default: a free one for each; one another graph holds fails)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.part_episodes < 1:
        ap.error("--episodes and --part-episodes must be >= 1")
    if any(not 0 < f <= 1.0 for f in a.fixations):
        ap.error("fixations must be in (0, 1]")
    from tqdm import tqdm

    from cartpole_control.sysid.collection import Collection, collect_cell
    from cartpole_sim.runtime.graph import GraphError

    cells = [(f, s) for f in a.fixations for s in a.sensors]
    command = " ".join(["python", "scripts/collect_sysid.py"] + (argv if argv is not None else sys.argv[1:]))
    plan = Collection(a.out, a.episodes, a.part_episodes, a.seed, a.domain_id, a.pole_model, command)
    results = []
    with tqdm(total=a.episodes * len(cells), unit="ep", desc="collect") as bar:
        for f, s in cells:
            try:
                results.append(collect_cell(plan, s, f, bar))
            except GraphError as e:
                print(f"collect_sysid: {s} l0={f}: {e}", file=sys.stderr)
                return 1
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
