#!/usr/bin/env python3
"""Tab. 1's H-infinity column by the paper's protocol, through the ROS graph (issue 31, item 5).

Per cell (--sensors x --fixations, one --pole-model) and pipeline (--pipelines; the names of
cartpole_control/paper_protocol.PIPELINES: `paper` is Appendix B as written, the others the
named changes of it), --datasets random datasets of 20,000 samples of the cell's own perceived z
(bags/sysid, scripts/collect_sysid.py) are identified by ARXHK and closed by H-infinity
controllers with Appendix E's epsilon (true z 5e-3, both CNNs 1e-6), held for every l0. Each
controller is checked against the true ZOH linearization, measured for its maximum stabilized
angle in-process with the cell's real renderer and CNN, written to RUNS/controllers/, and run
for --episodes episodes through the ROS graph by the sweep driver (one cell per controller,
recorded to bags/paper_protocol/, scored from its bag). The column is the median over the
datasets.

Everything resumes: designs are cached by code, data and pipeline in RUNS/designs.jsonl, graph
runs are kept in RUNS/sweep/cells.jsonl with their provenance. Written to --out:
paper_protocol.json ({"paper_protocol": [{"sensor", "l0", "samples", "method", "stable",
"rewards", "max_angle_deg", "median_reward", "median_se", ...}]}) and paper_protocol.md.
Without the bags it exits 2 naming the command that records them.

Examples:
  python scripts/paper_protocol.py                                   # 12 cells, both pipelines
  python scripts/paper_protocol.py --sensors true --fixations 1.0 --pipelines paper --episodes 20
"""
from __future__ import annotations

import argparse
import sys

SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS; the package is imported after parsing
PIPELINES = ("paper", "orders")  # cartpole_sim.experiments.paper_protocol.PIPELINES (tested to agree)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(SENSORS), help="observations (default: all)")
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7], help="l0 [m]")
    ap.add_argument("--pipelines", nargs="+", choices=PIPELINES, default=list(PIPELINES),
                    help="ARXHK pipelines (default: both)")
    ap.add_argument("--pole-model", choices=("point_mass", "uniform_rod"), default="point_mass",
                    help="the plant (uniform_rod: the paper's PyBullet pole; needs its _rod bags)")
    ap.add_argument("--datasets", type=int, default=7, help="random datasets per cell (Appendix E: 7)")
    ap.add_argument("--episodes", type=int, default=100, help="graph episodes per controller (Tab. 1: 100)")
    ap.add_argument("--workers", type=int, default=1, help="graphs at once (each is 4 processes)")
    ap.add_argument("--out", default=None, help="where the report goes (default: reports/control)")
    ap.add_argument("--runs", default=None, help="designs, controllers and graph records "
                    "(default: runs/paper_protocol, not committed)")
    ap.add_argument("--report-only", action="store_true",
                    help="write the report from what --runs holds, whatever code made it; runs nothing")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.datasets < 1 or a.episodes < 1 or a.workers < 1:
        ap.error("--datasets, --episodes and --workers must be at least 1")
    from cartpole_control.sysid.cell_data import MissingData
    from cartpole_sim.experiments.paper_protocol import ProtocolPlan, run_protocol

    args = [x for x in (sys.argv[1:] if argv is None else argv) if x != "--report-only"]
    command = "python scripts/paper_protocol.py " + " ".join(args)
    given = {k: v for k, v in (("out", a.out), ("runs", a.runs)) if v is not None}
    plan = ProtocolPlan(a.sensors, a.fixations, a.pipelines, a.pole_model, a.datasets, a.episodes, a.workers,
                        a.report_only, command=command.strip(), **given)
    try:
        run_protocol(plan)
    except MissingData as e:
        print(f"paper_protocol: {e}; nothing was written", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
