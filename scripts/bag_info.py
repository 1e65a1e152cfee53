#!/usr/bin/env python3
"""Summarize a recorded bag without a ROS install: topics, types, counts, duration, episodes.

Reads a rosbag2 directory (metadata.yaml + MCAP) or a single .mcap file. A bag whose recorder
was killed (no metadata.yaml, or a file without its summary) is read up to its last complete
chunk and reported as truncated; --repair rebuilds a complete MCAP file and metadata.yaml
from what is there (the damaged file is kept as <file>.damaged).

Examples:
  python scripts/bag_info.py bags/run1
  python scripts/bag_info.py bags/run1 --episodes        # per-episode steps and end reason
  python scripts/bag_info.py bags/killed_run --repair
  python scripts/bag_info.py bags/run1 --json            # last line: JSON
"""
from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from cartpole_sim.bags.reader import BagReader, repair  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="bag directory (or .mcap file)")
    ap.add_argument("--repair", action="store_true", help="rebuild a killed recorder's bag")
    ap.add_argument("--episodes", action="store_true", help="list every episode")
    ap.add_argument("--json", action="store_true", help="end with one JSON line")
    a = ap.parse_args(argv)
    if not os.path.exists(a.bag):
        print(f"bag_info: {a.bag} does not exist", file=sys.stderr)
        return 2
    try:
        if a.repair:
            report = repair(a.bag)
            if report["repaired"]:
                print(f"repaired {a.bag}: recovered {report['recovered']} messages "
                      f"({'truncated file' if report['truncated'] else 'metadata.yaml missing'}); "
                      f"damaged file kept as {report['damaged_file']}")
            else:
                print(f"{a.bag} is complete; nothing to repair")
        reader = BagReader(a.bag)
        info = reader.info()
    except FileNotFoundError as e:
        print(f"bag_info: {e}", file=sys.stderr)
        return 2
    print(f"bag:       {info['path']}")
    print(f"duration:  {info['duration_s']:.3f} s")
    print(f"messages:  {info['messages']}")
    print(f"episodes:  {info['episodes']}")
    if info["truncated"]:
        print("state:     TRUNCATED (recorder did not close it); read up to the last complete "
              "chunk; run with --repair to rebuild metadata.yaml")
    print("topics:")
    width = max((len(t) for t in info["topics"]), default=0)
    for name, t in sorted(info["topics"].items()):
        print(f"  {name:<{width}}  {t['count']:>8}  {t['type']}")
    if a.episodes:
        for ep in reader.episodes():
            print(f"  episode {ep.index}: {ep.steps} steps ({ep.reason}), {len(ep.stamp_ns)} frames")
    if a.json:
        print(json.dumps({k: info[k] for k in ("topics", "duration_s", "episodes", "messages", "truncated")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
