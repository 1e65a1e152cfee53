"""Perception node: turns sim frames into the fixation depth z on /cartpole/fixation.

Parameters: ``sensor`` (true | depth | rgb), ``fixation`` (l0 [m], picks the model),
``model_path`` (optional, overrides cartpole_perception/models/<sensor>_l0_<l0>.pt),
``stats_path`` (optional: counters written there as JSON at exit), ``torch_threads`` (CNN
threads, default 1), ``fixation_readers`` (default 1: the input is subscribed only once that many
readers of /cartpole/fixation are matched, so no z is published to nobody at start-up; 0 for
none), ``run_id`` (run_graph sets it: only images and joint states of that run are used, the
others counted in ``foreign``; cartpole_sim/runtime/run_identity.py).

``true`` computes z = h + l0 sin(theta) from the ground-truth joint states, so the noise-free
case runs through the same graph. ``depth`` (32FC1 metres) and ``rgb`` (rgb8) run the trained
CNN on each image and publish z stamped with the image's stamp. An image of the wrong
encoding or size is rejected: logged (throttled), counted in ``rejected_images``, never a
crash and never a z. A missing model fails at start with the path and the command that
trains it (exit code 2).

It acknowledges each episode start on /cartpole/episode_ack (role perception) once its input
and its output are matched; a graph's sim awaits that before the first frame (protocol.py).
"""
from __future__ import annotations

import json
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.plant.fixation import fixation_depth
from cartpole_sim.plant.model import check_fixation
from cartpole_sim.runtime.process import run_node
from cartpole_sim.runtime.run_identity import RunIdentity

from cartpole_perception.estimator import SENSORS, BadImage, FixationEstimator, model_path  # noqa: F401 (model_path re-exported)

ENCODINGS = {"depth": ("32FC1", np.float32, 1), "rgb": ("rgb8", np.uint8, 3)}


def image_array(msg: Image, sensor: str) -> np.ndarray:
    """The pixels of a sensor_msgs/Image as the estimator expects them (BadImage otherwise)."""
    encoding, dtype, channels = ENCODINGS[sensor]
    if msg.encoding != encoding:
        raise BadImage(f"{sensor} image must have encoding {encoding}, got {msg.encoding!r}")
    itemsize = np.dtype(dtype).itemsize
    row = msg.width * channels * itemsize
    if msg.step != row or len(msg.data) != msg.height * row or msg.is_bigendian:
        raise BadImage(f"{sensor} image of {msg.width}x{msg.height} needs step {row} and "
                       f"{msg.height * row} little-endian bytes, got step {msg.step}, "
                       f"{len(msg.data)} bytes")
    shape = (msg.height, msg.width) if channels == 1 else (msg.height, msg.width, channels)
    return np.frombuffer(bytes(msg.data), dtype=dtype).reshape(shape)


class PerceptionNode(Node):
    def __init__(self) -> None:
        super().__init__("cartpole_perception")
        # dynamic typing: `-p sensor:=true` arrives as a YAML bool, and means "true" here.
        self.declare_parameter("sensor", "true", ParameterDescriptor(
            dynamic_typing=True, description="true | depth | rgb"))
        self.declare_parameter("fixation", 1.0, ParameterDescriptor(description="l0 [m]"))
        self.declare_parameter("model_path", "", ParameterDescriptor(
            description="CNN checkpoint; default cartpole_perception/models/<sensor>_l0_<l0>.pt"))
        self.declare_parameter("stats_path", "")
        self.declare_parameter("fixation_readers", 1, ParameterDescriptor(
            description="subscribe to the input once this many readers of /cartpole/fixation match"))
        self.declare_parameter("run_id", "", ParameterDescriptor(
            description="the run whose frames to use (run_graph sets it); empty: every frame"))
        self.declare_parameter("torch_threads", 1, ParameterDescriptor(
            description="threads of the CNN; 1 leaves a core to the sim (2: ~30% faster alone)"))
        sensor = self.get_parameter("sensor").value
        self.sensor = "true" if sensor is True else str(sensor)
        if self.sensor not in SENSORS:
            raise ValueError(f"parameter sensor must be one of {SENSORS}, got {self.sensor!r}")
        self.fixation_m = check_fixation(self.get_parameter("fixation").value)
        threads = int(self.get_parameter("torch_threads").value)
        if threads < 1:
            raise ValueError(f"parameter torch_threads must be >= 1, got {threads}")
        if self.sensor != "true":
            import torch  # here: a true-z node has no CNN and starts without torch

            torch.set_num_threads(threads)
        self.estimator = FixationEstimator(self.sensor, self.fixation_m,
                                           model_file=self.get_parameter("model_path").value or None)
        self.stats = {"published": 0, "rejected_images": 0, "rejected_joint_states": 0}
        self.identity = RunIdentity(self.get_parameter("run_id").value)
        self.pub = self.create_publisher(PointStamped, proto.FIXATION_TOPIC, proto.HANDSHAKE_QOS)
        # Discovery is asymmetric: a controller can see this publisher (and ack the sim) before
        # this publisher has matched the controller's reader, and a fixation published then is
        # lost (volatile). So the input is subscribed only once `fixation_readers` readers are
        # matched; the sim waits for that subscription before its first frame.
        self.fixation_readers = int(self.get_parameter("fixation_readers").value)
        if self.fixation_readers < 0:
            raise ValueError(f"parameter fixation_readers must be >= 0, got {self.fixation_readers}")
        self.input = None
        self.wait_timer = self.create_timer(0.01, self.subscribe_when_read)
        self.subscribe_when_read()
        # the reset handshake (cartpole_sim/runtime/protocol.py, step 1): each start of the run is
        # acknowledged once input and output are matched, so no first frame goes unheard
        self.pub_ack = self.create_publisher(DiagnosticArray, proto.EPISODE_ACK_TOPIC, proto.EPISODE_QOS)
        self.create_subscription(DiagnosticArray, proto.EPISODE_TOPIC, self.on_episode, proto.EPISODE_QOS)

    def on_episode(self, msg: DiagnosticArray) -> None:
        if not self.identity.admit(msg.header.frame_id, proto.EPISODE_TOPIC):
            return
        event = proto.parse_episode_event(msg)
        if (event is None or event["kind"] != proto.START or self.input is None
                or self.input.get_publisher_count() == 0):
            return  # not a start, or not ready to hear its first frame: the sim repeats it
        self.pub_ack.publish(proto.episode_event(proto.ACK, event["episode"], event["stamp_ns"],
                                                 frame_id=self.identity.frame(), node=self.get_name(),
                                                 role=proto.PERCEPTION))

    def subscribe_when_read(self) -> None:
        if self.input is not None or self.pub.get_subscription_count() < self.fixation_readers:
            return
        self.wait_timer.cancel()
        if self.sensor == "true":
            self.input = self.create_subscription(JointState, proto.JOINT_STATES_TOPIC, self.on_joint_states,
                                                  proto.reader_qos())
        else:
            topic = proto.DEPTH_TOPIC if self.sensor == "depth" else proto.COLOR_TOPIC
            self.input = self.create_subscription(Image, topic, self.on_image, proto.reader_qos(images=True))

    def publish(self, header, z: float) -> None:
        out = PointStamped()
        out.header = header
        out.point.x = float(z)
        self.pub.publish(out)
        self.stats["published"] += 1

    def on_joint_states(self, msg: JointState) -> None:
        if not self.identity.admit(msg.header.frame_id, proto.JOINT_STATES_TOPIC):
            return
        try:
            state = proto.state_from_joint_states(msg)
        except ValueError as e:
            self.stats["rejected_joint_states"] += 1
            self.get_logger().error(f"rejected joint states ({self.stats['rejected_joint_states']} so far): "
                                    f"{e}", throttle_duration_sec=1.0)
            return
        self.publish(msg.header, fixation_depth(state[0], state[2], self.fixation_m))

    def on_image(self, msg: Image) -> None:
        if not self.identity.admit(msg.header.frame_id, self.input.topic_name):
            return
        try:
            z = self.estimator.from_image(image_array(msg, self.sensor))
        except BadImage as e:
            self.stats["rejected_images"] += 1
            self.get_logger().error(f"rejected image ({self.stats['rejected_images']} so far): {e}",
                                    throttle_duration_sec=1.0)
            return
        self.publish(msg.header, z)

    def on_exit(self) -> None:
        path = self.get_parameter("stats_path").value
        if path:
            n = max(self.estimator.inferences, 1)
            with open(path, "w") as f:
                json.dump({**self.stats, "foreign": self.identity.foreign, "infer_ms_mean": 1e3 * self.estimator.infer_s_total / n}, f)


def main(args=None) -> int:
    return run_node("cartpole_perception", PerceptionNode, args)


if __name__ == "__main__":
    sys.exit(main())
