"""Test helper process: publish known messages on the graph's topics, then exit.

`known_messages(seed, n)` gives the values, so a test can compare what a bag holds with what
was published. The process waits until every publisher has a subscriber (the recorder),
publishes n messages per topic, and waits until all are acknowledged.
"""
import math
import sys
import time

import numpy as np


TOPICS = ["/cartpole/joint_states", "/cartpole/camera/depth/image_raw", "/cartpole/fixation",
          "/cartpole/force", "/cartpole/episode"]


def known_messages(seed: int, n: int) -> dict[str, list[dict]]:
    """Plain-value descriptions of the messages, per topic."""
    rng = np.random.default_rng(seed)
    out = {t: [] for t in TOPICS}
    for k in range(n):
        stamp = (k, 1000 * k + 7)
        out["/cartpole/joint_states"].append({
            "stamp": stamp, "name": ["cart_slider", "pole_hinge"],
            "position": rng.normal(size=2).tolist(), "velocity": rng.normal(size=2).tolist(),
            "effort": [float(k), 0.0]})
        depth = rng.uniform(1.0, 4.0, size=(6, 5)).astype(np.float32)
        depth[0, 0] = math.inf
        out["/cartpole/camera/depth/image_raw"].append({"stamp": stamp, "depth": depth})
        out["/cartpole/fixation"].append({"stamp": stamp, "z": float(rng.normal())})
        out["/cartpole/force"].append({"stamp": stamp, "u": float(rng.uniform(-10, 10))})
        out["/cartpole/episode"].append({"stamp": stamp, "kind": "start" if k % 2 == 0 else "end",
                                         "episode": k // 2 + 1})
    return out


def main(seed: int, n: int) -> int:
    import rclpy
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.duration import Duration
    from sensor_msgs.msg import Image, JointState

    from cartpole_sim.runtime import protocol as proto

    rclpy.init()
    node = rclpy.create_node("publish_known")
    types = {"/cartpole/joint_states": JointState, "/cartpole/camera/depth/image_raw": Image,
             "/cartpole/fixation": PointStamped, "/cartpole/force": WrenchStamped}
    pubs = {t: node.create_publisher(c, t, proto.HANDSHAKE_QOS) for t, c in types.items()}
    from diagnostic_msgs.msg import DiagnosticArray
    pubs["/cartpole/episode"] = node.create_publisher(DiagnosticArray, "/cartpole/episode", proto.EPISODE_QOS)
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("publish_known: no subscriber", file=sys.stderr)
            return 1
        time.sleep(0.05)
    time.sleep(0.5)
    values = known_messages(seed, n)
    for k in range(n):
        v = values["/cartpole/joint_states"][k]
        js = JointState(name=v["name"], position=v["position"], velocity=v["velocity"], effort=v["effort"])
        js.header.stamp.sec, js.header.stamp.nanosec = v["stamp"]
        pubs["/cartpole/joint_states"].publish(js)
        v = values["/cartpole/camera/depth/image_raw"][k]
        img = Image(height=6, width=5, encoding="32FC1", step=20, data=v["depth"].tobytes())
        img.header.stamp.sec, img.header.stamp.nanosec = v["stamp"]
        pubs["/cartpole/camera/depth/image_raw"].publish(img)
        v = values["/cartpole/fixation"][k]
        p = PointStamped()
        p.header.stamp.sec, p.header.stamp.nanosec = v["stamp"]
        p.point.x = v["z"]
        pubs["/cartpole/fixation"].publish(p)
        v = values["/cartpole/force"][k]
        w = WrenchStamped()
        w.header.stamp.sec, w.header.stamp.nanosec = v["stamp"]
        w.wrench.force.x = v["u"]
        pubs["/cartpole/force"].publish(w)
        v = values["/cartpole/episode"][k]
        pubs["/cartpole/episode"].publish(proto.episode_event(
            v["kind"], v["episode"], v["stamp"][0] * 1_000_000_000 + v["stamp"][1]))
    for p in pubs.values():
        p.wait_for_all_acked(Duration(seconds=10))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]), int(sys.argv[2])))
