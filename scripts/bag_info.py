#!/usr/bin/env python3
"""Summarize a recorded bag without a ROS install: topics, types, counts, duration, episodes,
and what ran (controller, sensor, l0, controller parameters such as --delay: the run record).

Reads a rosbag2 directory (metadata.yaml + MCAP) or a single .mcap file. A bag whose recorder
was killed (no metadata.yaml, or a file without its summary) is read up to its last complete
chunk and reported as truncated; --repair rebuilds a complete MCAP file and metadata.yaml
from what is there (the damaged file is kept as <file>.damaged). The summary is
cartpole_sim/bags/summary.py.

Examples:
  python scripts/bag_info.py bags/run1
  python scripts/bag_info.py bags/run1 --episodes        # per-episode steps and end reason
  python scripts/bag_info.py bags/killed_run --repair
  python scripts/bag_info.py bags/run1 --json            # last line: JSON
"""
from __future__ import annotations

import argparse
import os
import sys


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="bag directory (or .mcap file)")
    ap.add_argument("--repair", action="store_true", help="rebuild a killed recorder's bag")
    ap.add_argument("--episodes", action="store_true", help="list every episode")
    ap.add_argument("--json", action="store_true", help="end with one JSON line")
    return ap


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    if not os.path.exists(a.bag):
        print(f"bag_info: {a.bag} does not exist", file=sys.stderr)
        return 2
    from cartpole_sim.bags.summary import describe  # after parsing: it imports the MCAP and ROS readers

    try:
        for line in describe(a.bag, fix=a.repair, episodes=a.episodes, json_line=a.json):
            print(line)
    except FileNotFoundError as e:
        print(f"bag_info: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
