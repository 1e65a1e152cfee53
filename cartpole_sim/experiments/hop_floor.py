"""The transport floor of one DDS hop, measured with the graph's own means (issue 33, item 1).

Two processes on a free ROS domain of this host, with the graph's environment (node_table.graph_env:
Fast DDS and the package's profile, discovery on this host) and executor (process.make_executor):
a *pinger* publishes a message of one kind on /hop/ping with the graph's publisher QoS
(protocol.HANDSHAKE_QOS) and waits, spinning its executor, for the answer; an *echo* takes it
with the graph's reader QoS (protocol.reader_qos), converts image data to numpy as the
perception node does (perception_node.image_array), and answers with a PointStamped on
/hop/pong. The round trip of kind K is therefore one hop of K plus one PointStamped hop:

    hop(point) = rtt(point) / 2,    hop(K) = rtt(K) - hop(point)   [ms, medians of the trips],

for K in KINDS: the messages a graph step carries (joint states or a camera image from the sim,
the fixation estimate, the force). A lockstep step runs three hops (sim -> perception ->
controller -> sim), so ``cell_floor`` of a cell is hop(its sim output) + hop(point) + hop(wrench).
``measure`` runs each kind's pair of processes and returns the floors; the loop benchmark
(bench.py) calls it in the same run as the graph cells, so both are measured on the same
machine under the same load.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

KINDS = ("point", "wrench", "joint_states", "depth", "rgb")
PING, PONG = "/hop/ping", "/hop/pong"
SIM_OUTPUT = {"true": "joint_states", "depth": "depth", "rgb": "rgb"}  # what the sim sends perception


def message(kind: str):
    """A message of `kind` the size a graph step sends (images of the camera's cropped size)."""
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from sensor_msgs.msg import JointState

    if kind == "point":
        return PointStamped()
    if kind == "wrench":
        return WrenchStamped()
    if kind == "joint_states":
        return JointState(name=["slider", "hinge"], position=[0.0, 0.0], velocity=[0.0, 0.0])
    from cartpole_sim.nodes.sim_node import image_msg
    from cartpole_sim.plant.camera import CameraConfig

    cam = CameraConfig()
    shape = (cam.render_height, cam.crop_width)
    if kind == "depth":
        return image_msg(np.zeros(shape, np.float32), "32FC1")
    if kind == "rgb":
        return image_msg(np.zeros(shape + (3,), np.uint8), "rgb8")
    raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")


def _types(kind: str):
    return type(message(kind))


def echo_main(kind: str) -> int:
    """The echo process: answer every /hop/ping of `kind` with a PointStamped on /hop/pong."""
    from geometry_msgs.msg import PointStamped
    from rclpy.node import Node

    from cartpole_sim.runtime import protocol as proto
    from cartpole_sim.runtime.process import run_node

    def make():
        node = Node("hop_echo")
        pub = node.create_publisher(PointStamped, PONG, proto.HANDSHAKE_QOS)

        def on_ping(msg):
            if kind in ("depth", "rgb"):
                from cartpole_perception.perception_node import image_array

                image_array(msg, kind)
            out = PointStamped()
            out.header.stamp = msg.header.stamp
            pub.publish(out)

        node.create_subscription(_types(kind), PING, on_ping, proto.reader_qos())
        return node

    return run_node("hop_echo", make)


def ping_main(kind: str, trips: int, warmup: int, out_path: str) -> int:
    """The pinger process: `warmup` + `trips` round trips, one at a time; writes the trip times
    [ms] to out_path as JSON."""
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.node import Node

    from cartpole_sim.runtime import protocol as proto
    from cartpole_sim.runtime.process import make_executor

    rclpy.init()
    node = Node("hop_ping")
    got = []
    node.create_subscription(PointStamped, PONG, lambda m: got.append(time.perf_counter()), proto.reader_qos())
    pub = node.create_publisher(_types(kind), PING, proto.HANDSHAKE_QOS)
    ex = make_executor()
    ex.add_node(node)
    t0 = time.monotonic()
    while pub.get_subscription_count() < 1 or node.count_publishers(PONG) < 1:
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() - t0 > 30:
            print("hop_ping: no echo matched within 30 s", file=sys.stderr)
            return 1
    msg = message(kind)
    times = []
    for i in range(warmup + trips):
        # Discovery is asymmetric: the echo's answer can be lost (volatile QoS) until its writer
        # has matched this reader, so a warm-up trip is sent again after 0.5 s; a timed trip
        # must be answered the first time.
        for attempt in range(10 if i < warmup else 1):
            got.clear()
            sent = time.perf_counter()
            pub.publish(msg)
            deadline = sent + (0.5 if i < warmup else 2.0)
            while not got and time.perf_counter() < deadline:
                ex.spin_once(timeout_sec=0.1)
            if got:
                break
        if not got:
            print(f"hop_ping: trip {i} unanswered", file=sys.stderr)
            return 1
        if i >= warmup:
            times.append(1e3 * (got[0] - sent))
    with open(out_path, "w") as f:
        json.dump(times, f)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def round_trip_ms(kind: str, trips: int = 2000, warmup: int = 200) -> list[float]:
    """Round-trip times [ms] of `kind` between two fresh processes on a free domain."""
    import tempfile

    from cartpole_sim.runtime.domains import acquire
    from cartpole_sim.runtime.node_table import graph_env

    lease = acquire(run_id="hop_floor")
    try:
        env = graph_env(lease.domain_id)
        cmd = [sys.executable, "-m", "cartpole_sim.experiments.hop_floor"]
        with tempfile.TemporaryDirectory(prefix="hop_floor_") as tmp:
            out = os.path.join(tmp, "trips.json")
            echo = subprocess.Popen(cmd + ["echo", kind], env=env, stdout=subprocess.DEVNULL, pass_fds=(lease.fd,))
            try:
                rc = subprocess.run(cmd + ["ping", kind, str(trips), str(warmup), out], env=env, pass_fds=(lease.fd,),
                                    timeout=300).returncode
            finally:
                echo.terminate()
                echo.wait(timeout=30)
            if rc != 0:
                raise RuntimeError(f"hop floor of {kind}: the pinger exited with {rc}")
            with open(out) as f:
                return json.load(f)
    finally:
        lease.release()


def measure(kinds=KINDS, trips: int = 2000) -> dict[str, float]:
    """hop_floor_ms: {kind: median one-hop time [ms]} (see the module docstring)."""
    rtt = {k: float(np.median(round_trip_ms(k, trips))) for k in dict.fromkeys(("point",) + tuple(kinds))}
    point = rtt["point"] / 2
    return {k: (point if k == "point" else v - point) for k, v in rtt.items()}


def cell_floor(hops: dict[str, float], sensor: str) -> float:
    """The three-hop floor of a lockstep step of `sensor`'s cell [ms]."""
    return hops[SIM_OUTPUT[sensor]] + hops["point"] + hops["wrench"]


if __name__ == "__main__":
    role, kind = sys.argv[1], sys.argv[2]
    if role == "echo":
        sys.exit(echo_main(kind))
    sys.exit(ping_main(kind, int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]))
