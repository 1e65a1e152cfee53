"""Test helper process: a burst of 1,000 garbage messages in BURST_S on every topic a node of the
H-infinity true-z graph subscribes to, then wait for SIGTERM and print what was sent (JSON).

- /cartpole/force (the sim): random stamps (zero, past, random, far future), half of them NaN,
  inf or huge forces;
- /cartpole/episode_ack (the sim): DiagnosticArrays that are no valid episode event;
- /cartpole/fixation (the controller): random stamps off the frame grid, half of them NaN;
- /cartpole/episode (the controller): DiagnosticArrays that are no valid episode event;
- /cartpole/joint_states (perception): joint states with missing or unknown joints.
Each publisher waits until it is matched before the burst, so every message can arrive.
Every message carries the run id given as the first argument (none without: then every one is
another run's, and the graph's run check must drop it).
"""
import json
import sys
import time

import numpy as np


SHARE = {"force": 250, "ack": 150, "fixation": 250, "episode": 100, "joint_states": 250}
# Spread over 3 s, at most about 85 messages a second reach any one subscription: a reader held
# off its CPU for over a second (4 processes on 2 cores) can still keep every one within its
# 100-deep history (protocol.HANDSHAKE_QOS). In 1 s, 26 of 250 fixations were once evicted
# unread under such load, counted by no node: DDS behaving as configured, the test miscounting.
BURST_S = 3.0


def main() -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from sensor_msgs.msg import JointState

    from cartpole_sim.runtime import protocol as proto

    frame_id = sys.argv[1] if len(sys.argv) > 1 else ""
    rng = np.random.default_rng(11)
    rclpy.init()
    node = rclpy.create_node("garbage_burst")
    q = proto.HANDSHAKE_QOS
    pubs = {"force": node.create_publisher(WrenchStamped, proto.FORCE_TOPIC, q),
            "ack": node.create_publisher(DiagnosticArray, proto.EPISODE_ACK_TOPIC, q),
            "fixation": node.create_publisher(PointStamped, proto.FIXATION_TOPIC, q),
            "episode": node.create_publisher(DiagnosticArray, proto.EPISODE_TOPIC, q),
            "joint_states": node.create_publisher(JointState, proto.JOINT_STATES_TOPIC, q)}
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("garbage_burst: not matched", file=sys.stderr)
            return 1
        time.sleep(0.05)
    time.sleep(1.0)  # let the graph run a little first

    def stamp(header):
        kind = rng.integers(4)
        sec = [0, 1, int(rng.integers(0, 2**31 - 1)), 2_000_000_000][kind]
        header.stamp.sec, header.stamp.nanosec = sec, int(rng.integers(1, 1_000_000_000)) if kind else 0

    def bad_event():
        status = [DiagnosticStatus(name=proto.EPISODE_STATUS_NAME, message=str(rng.choice(["ack", "start", "end"])),
                                   values=[KeyValue(key="episode", value=str(rng.choice(["x", "", "1.5"])))]),
                  DiagnosticStatus(name="garbage", message="ack")]
        return DiagnosticArray(status=[status[int(rng.integers(2))]])

    order = [k for k, n in SHARE.items() for _ in range(n)]
    rng.shuffle(order)
    sent = {k: 0 for k in SHARE}
    t0 = time.monotonic()
    for i, kind in enumerate(order):
        if kind == "force":
            msg = WrenchStamped()
            stamp(msg.header)
            msg.wrench.force.x = float(rng.choice([np.nan, np.inf, 1e12, rng.uniform(-10, 10)]))
        elif kind == "fixation":
            msg = PointStamped()
            stamp(msg.header)
            msg.point.x = float(rng.choice([np.nan, rng.uniform(-1, 1)]))
        elif kind == "joint_states":
            names = [[], ["cart_slider"], ["a", "b"]][int(rng.integers(3))]
            msg = JointState(name=names, position=[0.1], velocity=[])
            stamp(msg.header)
        else:
            msg = bad_event()
        msg.header.frame_id = frame_id
        pubs[kind].publish(msg)
        sent[kind] += 1
        time.sleep(max(0.0, t0 + BURST_S * (i + 1) / len(order) - time.monotonic()))
    print(json.dumps({"sent": sent, "burst_s": time.monotonic() - t0, "burst_end": time.monotonic()}), flush=True)
    try:
        while True:
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    import signal

    signal.signal(signal.SIGTERM, lambda *a: (_ for _ in ()).throw(KeyboardInterrupt()))
    sys.exit(main())
