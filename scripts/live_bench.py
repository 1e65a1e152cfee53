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
import json
import os
import socket
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from cartpole_sim import protocol as proto  # noqa: E402
from cartpole_sim.graph import CONTROLLERS, GraphError, GraphSpec, run_graph  # noqa: E402

CLIENT = os.path.join(ROOT, "scripts", "live_client.py")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


CLIENT_TOPICS = {
    "depth": [proto.DEPTH_TOPIC],
    "layout": [proto.DEPTH_TOPIC, proto.FIXATION_TOPIC, proto.LIVE_Z_TRUE_CHANNEL, proto.LIVE_Z_ERROR_CHANNEL,
               proto.FORCE_TOPIC, proto.LIVE_EVENTS_CHANNEL, proto.EPISODE_TOPIC],
    "all": None,
}


def one_run(spec: GraphSpec, live: bool, timeout_s: float, client_kind: str = "depth") -> dict:
    client = None
    if live:
        spec.live, spec.live_port = True, free_port()
        topics = CLIENT_TOPICS[client_kind]
        client = subprocess.Popen([sys.executable, CLIENT, "--port", str(spec.live_port), "--duration", "3600",
                                   "--connect-timeout", "120"] + (["--topics", *topics] if topics else []),
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    else:
        spec.live = False
    try:
        r = run_graph(spec, timeout_s=timeout_s)
    finally:
        if client is not None:
            try:
                out, _ = client.communicate(timeout=30)  # it ends when the server closes
            except subprocess.TimeoutExpired:
                client.kill()
                out, _ = client.communicate()
    row = {"live": live, "steps_per_s": r["steps_per_s"], "steps": r["steps"], "wall_s": r["wall_s"],
           "mean_reward": r["mean_reward"], "lockstep_timeouts": r["lockstep_timeouts"]}
    if live:
        summary = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
        got = summary.get("messages", {})
        ls = r.get("live_stats", {})
        row.update({"client_depth_frames": got.get(proto.DEPTH_TOPIC, 0),
                    "client_messages": sum(got.values()),
                    "client_receiving_s": summary.get("receiving_s"),
                    "live_forwarded_depth": ls.get("forwarded", {}).get(proto.DEPTH_TOPIC),
                    "live_throttled_depth": ls.get("throttled", {}).get(proto.DEPTH_TOPIC),
                    "live_missed": ls.get("missed"),
                    "slow_client_warnings": ls.get("slow_client_warnings")})
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", choices=sorted(CONTROLLERS), default="hinf")
    ap.add_argument("--sensor", choices=("true", "depth", "rgb"), default="depth")
    ap.add_argument("--images", choices=("depth", "both"), default="depth",
                    help="images the sim renders (depth at least: the client receives depth images)")
    ap.add_argument("--fixation", type=float, default=1.0)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", type=int, default=3, help="runs of each kind, interleaved")
    ap.add_argument("--client", choices=sorted(CLIENT_TOPICS), default="depth",
                    help="what the connected client subscribes to (default depth: the depth images)")
    ap.add_argument("--live-image-rate", type=float, default=30.0, help="the live view's image rate cap (0: all)")
    ap.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per run")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON line last")
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.runs < 1:
        ap.error("--episodes and --runs must be >= 1")
    if not 0.0 < a.fixation <= 1.0:
        ap.error(f"--fixation must be in (0, 1], got {a.fixation}")
    if a.sensor == "rgb" and a.images == "depth":
        a.images = "both"
    rows = []
    try:
        for i in range(a.runs):
            for live in (False, True):
                spec = GraphSpec(controller=a.controller, sensor=a.sensor, fixation=a.fixation,
                                 episodes=a.episodes, seed=a.seed, domain_id=a.domain_id, images=a.images,
                                 live_image_rate_hz=a.live_image_rate)
                row = one_run(spec, live, a.timeout, a.client)
                rows.append(row)
                extra = (f", client: {row['client_depth_frames']} depth frames of {row['client_messages']} "
                         f"messages" if live else "")
                print(f"run {i + 1} {'with' if live else 'without'} --live: {row['steps_per_s']:.1f} steps/s "
                      f"({row['steps']} steps, reward {row['mean_reward']:.1f}{extra})", file=sys.stderr)
    except GraphError as e:
        print(f"live_bench: {e}", file=sys.stderr)
        return 1
    without = statistics.median(r["steps_per_s"] for r in rows if not r["live"])
    with_ = statistics.median(r["steps_per_s"] for r in rows if r["live"])
    print(f"median steps/s: without {without:.1f}, with --live {with_:.1f}: ratio {with_ / without:.3f} "
          f"(target >= 0.90)", file=sys.stderr)
    if a.json:
        print(json.dumps({"controller": a.controller, "sensor": a.sensor, "images": a.images,
                          "fixation": a.fixation, "episodes": a.episodes, "seed": a.seed,
                          "live_image_rate_hz": a.live_image_rate, "client": a.client, "runs": rows,
                          "median_without": without, "median_with": with_, "ratio": with_ / without}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
