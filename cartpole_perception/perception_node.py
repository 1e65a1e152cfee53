"""Perception node: turns sim frames into the fixation depth z on /cartpole/fixation.

``sensor`` = ``true`` computes z = h + l0 sin(theta) from the ground-truth joint states, so
the noise-free case runs through the same graph. ``depth`` and ``rgb`` need a trained CNN
(cartpole_perception/models/); until one exists for the asked fixation the node refuses to
start and says so.
"""
from __future__ import annotations

import os
import sys

from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cartpole_sim import protocol as proto
from cartpole_sim.fixation import fixation_depth
from cartpole_sim.model import check_fixation
from cartpole_sim.process import run_node

SENSORS = ("true", "depth", "rgb")
MODEL_DIR = os.path.join(os.path.dirname(__file__), "models")


def model_path(sensor: str, fixation_m: float) -> str:
    return os.path.join(MODEL_DIR, f"{sensor}_l0_{fixation_m:.2f}.pt")


class PerceptionNode(Node):
    def __init__(self) -> None:
        super().__init__("cartpole_perception")
        # dynamic typing: `-p sensor:=true` arrives as a YAML bool, and means "true" here.
        self.declare_parameter("sensor", "true", ParameterDescriptor(
            dynamic_typing=True, description="true | depth | rgb"))
        self.declare_parameter("fixation", 1.0)
        sensor = self.get_parameter("sensor").value
        self.sensor = "true" if sensor is True else str(sensor)
        if self.sensor not in SENSORS:
            raise ValueError(f"parameter sensor must be one of {SENSORS}, got {self.sensor!r}")
        self.fixation_m = check_fixation(self.get_parameter("fixation").value)
        if self.sensor != "true":
            path = model_path(self.sensor, self.fixation_m)
            raise FileNotFoundError(
                f"no perception model for sensor={self.sensor} at l0={self.fixation_m}: {path} does "
                f"not exist. The CNN perception (issue 3) has not landed yet; use sensor:=true.")
        self.pub = self.create_publisher(PointStamped, proto.FIXATION_TOPIC, proto.HANDSHAKE_QOS)
        self.create_subscription(JointState, proto.JOINT_STATES_TOPIC, self.on_joint_states,
                                 proto.HANDSHAKE_QOS)

    def on_joint_states(self, msg: JointState) -> None:
        state = proto.state_from_joint_states(msg)
        out = PointStamped()
        out.header = msg.header
        out.point.x = fixation_depth(state[0], state[2], self.fixation_m)
        self.pub.publish(out)


def main(args=None) -> int:
    return run_node("cartpole_perception", PerceptionNode, args)


if __name__ == "__main__":
    sys.exit(main())
