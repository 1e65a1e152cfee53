#!/usr/bin/env python3
"""Lockstep steps/s with and without the live view, runs interleaved, medians compared.

Runs the same seeded graph (run_graph) --runs times without and --runs times with --live,
alternating (without, with, without, ...) so that a change in the machine's load hits both
alike; during each live run one Foxglove WebSocket client (scripts/live_client.py) is connected,
counting what it receives, subscribed to (--client) the depth images only ("depth", the
target's case), the channels the shipped layout shows ("layout": depth images, z-hat, true z,
z error, force, episode events) or every channel ("all"). Prints one line per run and the
medians, and with --json a last stdout line: the runs, the medians and their ratio (the target
of issue 20: with / without >= 0.90).

Examples:
  python scripts/live_bench.py --controller hinf --sensor depth --episodes 20 --runs 3
  python scripts/live_bench.py --controller hinf --sensor true --images depth --episodes 20 --runs 3 --json
"""
from __future__ import annotations

import argparse
import os
import sys

CLIENT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "live_client.py")
# Copies of the package's names (test/test_scripts_cli.py checks them); the package is imported
# after parsing, so that --help needs no ROS.
SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS
CONTROLLERS = ("zero", "lqr", "hinf", "excitation", "sac", "mpc", "scheduled")  # the keys of cartpole_sim.runtime.graph.CONTROLLERS
CLIENT_TOPICS = ("depth", "layout", "all")  # the keys of cartpole_sim.experiments.live_bench.CLIENT_TOPICS


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", choices=sorted(CONTROLLERS), default="hinf",
                    help="the graph's controller (default: hinf)")
    ap.add_argument("--sensor", choices=SENSORS, default="depth", help="what perception sees (default: depth)")
    ap.add_argument("--images", choices=("depth", "both"), default="depth",
                    help="images the sim renders (depth at least: the client receives depth images)")
    ap.add_argument("--fixation", type=float, default=1.0, help="l0 [m] (default: 1.0)")
    ap.add_argument("--episodes", type=int, default=20, help="episodes per run (default: 20)")
    ap.add_argument("--seed", type=int, default=0,
                    help="seed of the initial states, the same in every run (default: 0)")
    ap.add_argument("--runs", type=int, default=3, help="runs of each kind, interleaved")
    ap.add_argument("--client", choices=sorted(CLIENT_TOPICS), default="depth",
                    help="what the connected client subscribes to (default depth: the depth images)")
    ap.add_argument("--live-image-rate", type=float, default=30.0, help="the live view's image rate cap (0: all)")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS_DOMAIN_ID of the graph (default: a free one; one another graph holds fails)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per run")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON line last")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    from cartpole_sim.experiments.live_bench import LiveBenchSpec, run

    try:
        spec = LiveBenchSpec(controller=a.controller, sensor=a.sensor, images=a.images, fixation_m=a.fixation,
                             episodes=a.episodes, seed=a.seed, runs=a.runs, client=a.client,
                             live_image_rate_hz=a.live_image_rate, domain_id=a.domain_id, timeout_s=a.timeout)
    except ValueError as e:
        ap.error(str(e))
    return run(spec, [sys.executable, CLIENT], json_line=a.json)


if __name__ == "__main__":
    sys.exit(main())
