"""Lockstep steps/s with and without the live view, runs interleaved, medians compared.

``run`` runs the same seeded graph (run_graph) ``runs`` times without and ``runs`` times with
the live view, alternating (without, with, without, ...) so that a change in the machine's load
hits both alike; during each live run one Foxglove WebSocket client (scripts/live_client.py,
cartpole_sim/live/client.py) is connected, counting what it receives, subscribed to
``CLIENT_TOPICS[client]``. The target of issue 20: median with / median without >= 0.90.
scripts/live_bench.py is its command line.
"""
from __future__ import annotations

import json
import socket
import statistics
import subprocess
import sys
from dataclasses import dataclass

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.cells import SENSORS
from cartpole_sim.runtime.graph import CONTROLLERS, GraphError, GraphSpec, run_graph

TARGET_RATIO = 0.90  # issue 20: with --live / without, medians
CLIENT_TOPICS = {
    "depth": [proto.DEPTH_TOPIC],  # the target's case
    "layout": [proto.DEPTH_TOPIC, proto.FIXATION_TOPIC, proto.LIVE_Z_TRUE_CHANNEL, proto.LIVE_Z_ERROR_CHANNEL,
               proto.FORCE_TOPIC, proto.LIVE_EVENTS_CHANNEL, proto.EPISODE_TOPIC],  # what the shipped layout shows
    "all": None,  # every advertised channel
}
IMAGES = ("depth", "both")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class LiveBenchSpec:
    """The runs to compare (the flags of scripts/live_bench.py); ValueError on a bad one. An RGB
    sensor renders both images (the client receives depth images)."""

    controller: str = "hinf"
    sensor: str = "depth"
    images: str = "depth"  # what the sim renders: depth at least
    fixation_m: float = 1.0
    episodes: int = 20
    seed: int = 0
    runs: int = 3  # of each kind, interleaved
    client: str = "depth"  # a key of CLIENT_TOPICS
    live_image_rate_hz: float = 30.0  # the live view's image rate cap (0: all)
    domain_id: int | None = None  # None: a free one (domains.py)
    timeout_s: float = 900.0  # per run

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.runs < 1:
            raise ValueError("--episodes and --runs must be >= 1")
        if not 0.0 < self.fixation_m <= 1.0:
            raise ValueError(f"--fixation must be in (0, 1], got {self.fixation_m}")
        if self.controller not in CONTROLLERS or self.sensor not in SENSORS or self.images not in IMAGES \
                or self.client not in CLIENT_TOPICS:
            raise ValueError(f"controller, sensor, images or client unknown: {self}")
        if self.sensor == "rgb" and self.images == "depth":
            self.images = "both"

    def graph_spec(self) -> GraphSpec:
        """A fresh GraphSpec of one run (live off; one_run sets it)."""
        return GraphSpec(controller=self.controller, sensor=self.sensor, fixation=self.fixation_m,
                         episodes=self.episodes, seed=self.seed, domain_id=self.domain_id, images=self.images,
                         live_image_rate_hz=self.live_image_rate_hz)


def client_counts(summary: dict, live_stats: dict) -> dict:
    """What a live run's client received (its summary line) and what the live view forwarded,
    throttled and missed (run_graph's live_stats)."""
    got = summary.get("messages", {})
    return {"client_depth_frames": got.get(proto.DEPTH_TOPIC, 0),
            "client_messages": sum(got.values()),
            "client_receiving_s": summary.get("receiving_s"),
            "live_forwarded_depth": live_stats.get("forwarded", {}).get(proto.DEPTH_TOPIC),
            "live_throttled_depth": live_stats.get("throttled", {}).get(proto.DEPTH_TOPIC),
            "live_missed": live_stats.get("missed"),
            "slow_client_warnings": live_stats.get("slow_client_warnings")}


def one_run(spec: GraphSpec, live: bool, timeout_s: float, client_kind: str, client_argv: list[str]) -> dict:
    """One graph run; with `live`, on a free port, with the client (client_argv: the command
    that starts scripts/live_client.py) connected for the whole run. Its row: live,
    steps_per_s, steps, wall_s, mean_reward, lockstep_timeouts and, live, client_counts."""
    client = None
    if live:
        spec.live, spec.live_port = True, free_port()
        topics = CLIENT_TOPICS[client_kind]
        client = subprocess.Popen(client_argv + ["--port", str(spec.live_port), "--duration", "3600",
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
        row.update(client_counts(summary, r.get("live_stats", {})))
    return row


def run_line(i: int, row: dict) -> str:
    """The progress line of run i (0-based) of a kind."""
    extra = (f", client: {row['client_depth_frames']} depth frames of {row['client_messages']} "
             f"messages" if row["live"] else "")
    return (f"run {i + 1} {'with' if row['live'] else 'without'} --live: {row['steps_per_s']:.1f} steps/s "
            f"({row['steps']} steps, reward {row['mean_reward']:.1f}{extra})")


def medians(rows: list[dict]) -> tuple[float, float]:
    """(median steps/s without the live view, median with it)."""
    without = statistics.median(r["steps_per_s"] for r in rows if not r["live"])
    with_ = statistics.median(r["steps_per_s"] for r in rows if r["live"])
    return without, with_


def run(spec: LiveBenchSpec, client_argv: list[str], json_line: bool = False) -> int:
    """The interleaved runs, a line each and the medians on stderr; with json_line the result as
    the last stdout line. Returns 0, or 1 when a graph fails (GraphError)."""
    rows = []
    try:
        for i in range(spec.runs):
            for live in (False, True):
                rows.append(one_run(spec.graph_spec(), live, spec.timeout_s, spec.client, client_argv))
                print(run_line(i, rows[-1]), file=sys.stderr)
    except GraphError as e:
        print(f"live_bench: {e}", file=sys.stderr)
        return 1
    without, with_ = medians(rows)
    print(f"median steps/s: without {without:.1f}, with --live {with_:.1f}: ratio {with_ / without:.3f} "
          f"(target >= {TARGET_RATIO:.2f})", file=sys.stderr)
    if json_line:
        print(json.dumps({"controller": spec.controller, "sensor": spec.sensor, "images": spec.images,
                          "fixation": spec.fixation_m, "episodes": spec.episodes, "seed": spec.seed,
                          "live_image_rate_hz": spec.live_image_rate_hz, "client": spec.client, "runs": rows,
                          "median_without": without, "median_with": with_, "ratio": with_ / without}))
    return 0
