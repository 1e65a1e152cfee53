"""Test helper process: send the perception node depth images of every wrong kind (encoding,
size, step, truncated, oversized, byte order, empty) and then a good one, and print (JSON) the
number of bad ones, the fixation estimates that come back keyed by stamp (the good one is
stamped len(bad) + 1 s) and the good image's true z.

The good image is a sim render at a known pose; its true z is printed too.
"""
import json
import sys
import time

import numpy as np



def main(fixation: float) -> int:
    import rclpy
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import Image

    from cartpole_sim.runtime import protocol as proto
    from cartpole_sim.plant.camera import Camera, CameraConfig
    from cartpole_sim.plant.fixation import fixation_depth
    from cartpole_sim.plant.physics import CartpoleWorld
    from cartpole_sim.nodes.sim_node import image_msg

    world = CartpoleWorld(fixation_m=fixation)
    world.reset([0.2, 0.0, 0.1, 0.0])
    _, depth = Camera(CameraConfig()).render(world.client)
    z_true = fixation_depth(0.2, 0.1, fixation)

    rclpy.init()
    node = rclpy.create_node("publish_images")
    got = {}
    pub = node.create_publisher(Image, proto.DEPTH_TOPIC, proto.HANDSHAKE_QOS)
    node.create_subscription(PointStamped, proto.FIXATION_TOPIC,
                             lambda m: got.__setitem__(m.header.stamp.sec, m.point.x), proto.HANDSHAKE_QOS)
    deadline = time.monotonic() + 30
    while (pub.get_subscription_count() == 0 or node.count_publishers(proto.FIXATION_TOPIC) == 0) \
            and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    def padded(step):  # the right pixels in rows of `step` bytes
        m = image_msg(depth, "32FC1")
        rows = np.zeros((depth.shape[0], step), np.uint8)
        rows[:, :depth.shape[1] * 4] = np.frombuffer(depth.astype(np.float32).tobytes(), np.uint8).reshape(depth.shape[0], -1)
        m.step, m.data = step, rows.tobytes()
        return m

    truncated = image_msg(depth, "32FC1")
    truncated.data = bytes(truncated.data)[:-10]
    big_endian = image_msg(depth, "32FC1")
    big_endian.is_bigendian = 1
    bad = [image_msg(depth.astype(np.float64), "64FC1"),  # wrong encoding
           image_msg((depth * 1000).astype(np.uint16), "16UC1"),  # depth in mm: wrong encoding
           image_msg(np.zeros(depth.shape + (3,), np.uint8), "rgb8"),  # a colour image
           image_msg(depth[:60], "32FC1"),  # wrong size
           image_msg(np.ascontiguousarray(depth.T), "32FC1"),  # transposed: the right byte count
           padded(depth.shape[1] * 4 + 16),  # row padding: another step
           truncated,  # fewer bytes than height x step
           image_msg(np.ones((1200, 1000), np.float32), "32FC1"),  # oversized (4.8 MB)
           big_endian,  # byte order
           image_msg(np.zeros((0, 0), np.float32), "32FC1")]  # empty
    images = bad + [image_msg(depth, "32FC1")]  # good, last
    for sec, msg in enumerate(images, start=1):
        msg.header.stamp.sec = sec
        pub.publish(msg)
    deadline = time.monotonic() + 10
    while len(images) not in got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + 0.5  # anything late for the bad ones would show up here
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({"z_true": z_true, "got": got, "bad": len(bad)}))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1])))
