"""Base ROS 2 node for a controller: episode resets, measurement in, stamped force out.

A controller is a plain object with ``reset()`` and ``act(measurement) -> force [N]``. This
node feeds it either the fixation estimate (/cartpole/fixation, the real controllers) or the
ground-truth joint states (/cartpole/joint_states, the oracle), and publishes each answer on
/cartpole/force stamped with the stamp of the measurement it answers. It implements the
controller's side of the reset protocol described in cartpole_sim/runtime/protocol.py. With the
``run_id`` parameter (run_graph sets it) it acts only on messages of its run and stamps its
own with the run (cartpole_sim/runtime/run_identity.py); the others are counted in ``foreign``.
With ``probe_amplitude`` a [N] > 0 every force gets a probe r ~ U[-a, a] added, one stream per
episode seeded by (``probe_seed``, episode number): sysid/excitation.py's ProbedController, from
whose bag the closed loop is identified (sysid/closed_loop.py).
"""
from __future__ import annotations

import json
from typing import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.runtime.process import run_node
from cartpole_sim.runtime.run_identity import RunIdentity

from cartpole_control.evaluation.delay import DelayedController
from cartpole_control.sysid.excitation import ProbedController

INPUTS = ("fixation", "joint_states")
# In lockstep the next frame is the last answered + 1 period; in realtime frames may be missed
# (a late answer, a lost message), so a measurement up to this many periods ahead is accepted.
MAX_FRAMES_AHEAD = 50


class ControllerNode(Node):
    def __init__(self, name: str, make_controller: Callable[[Node], object], input_kind: str) -> None:
        super().__init__(name)
        if input_kind not in INPUTS:
            raise ValueError(f"input must be one of {INPUTS}, got {input_kind!r}")
        self.declare_parameter("stats_path", "")
        self.declare_parameter("control_period_s", CartpoleParams().control_period_s)
        self.declare_parameter("run_id", "")
        self.declare_parameter("probe_amplitude", 0.0)  # [N]; > 0 adds the probe of sysid/excitation.py
        self.declare_parameter("probe_seed", 0)
        self.declare_parameter("delay", 0)  # [control periods] the controller's input lags the frame
        self.identity = RunIdentity(self.get_parameter("run_id").value)
        self.frame_id = self.identity.frame()
        self.tau_ns = int(round(self.get_parameter("control_period_s").value * 1e9))
        if self.tau_ns <= 0:
            raise ValueError("parameter control_period_s must be > 0")
        self.controller = make_controller(self)
        probe = float(self.get_parameter("probe_amplitude").value)
        if probe < 0:
            raise ValueError(f"parameter probe_amplitude must be >= 0, got {probe}")
        if probe > 0:
            # a small i.i.d. probe on the force, to identify the closed loop from the bag
            self.controller = ProbedController(self.controller, probe, int(self.get_parameter("probe_seed").value))
        delay = self.get_parameter("delay").value
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ValueError(f"parameter delay must be a whole number of control periods >= 0, got {delay!r}")
        if delay and probe > 0:
            raise ValueError("parameters delay and probe_amplitude cannot be combined")
        self.delayed = delay > 0
        if self.delayed:
            self.controller = DelayedController(self.controller, delay)
        self.episode = 0
        self.episode_start_ns = -1
        self.last_answered_ns = -1
        self.last_force: WrenchStamped | None = None  # the answer to last_answered_ns
        self.last_measurement = None  # what it answered
        self.stats = {"resets": 0, "answered": 0, "repeated": 0, "dropped_before_start": 0, "reset_races": 0,
                      "measurements_rejected": 0, "events_rejected": 0, "answered_per_episode": {}}
        q = proto.HANDSHAKE_QOS
        self.pub = self.create_publisher(WrenchStamped, proto.FORCE_TOPIC, q)
        self.pub_ack = self.create_publisher(DiagnosticArray, proto.EPISODE_ACK_TOPIC, proto.EPISODE_QOS)
        self.create_subscription(DiagnosticArray, proto.EPISODE_TOPIC, self.on_episode, proto.EPISODE_QOS)
        if input_kind == "fixation":
            self.input = self.create_subscription(PointStamped, proto.FIXATION_TOPIC, self.on_fixation,
                                                  proto.reader_qos())
        else:
            self.input = self.create_subscription(JointState, proto.JOINT_STATES_TOPIC, self.on_joint_states,
                                                  proto.reader_qos())

    def on_episode(self, msg: DiagnosticArray) -> None:
        if not self.identity.admit(msg.header.frame_id, proto.EPISODE_TOPIC):
            return
        event = proto.parse_episode_event(msg)
        if event is None:
            self.stats["events_rejected"] += 1
            return
        if event["kind"] != proto.START:
            return
        start = event["stamp_ns"]
        if (event["episode"], start) == (self.episode, self.episode_start_ns):
            self.ack(start)  # a repeated start (our ack may have been lost): no second reset
            return
        if self.last_answered_ns >= start:
            self.stats["reset_races"] += 1
            self.get_logger().error(
                f"episode {event['episode']} start (stamp {start}) arrived after a measurement "
                f"of that episode was answered")
        self.controller.reset()
        self.episode, self.episode_start_ns = event["episode"], start
        self.stats["resets"] += 1
        self.stats["answered_per_episode"][str(self.episode)] = 0
        self.ack(start)

    def ack(self, start: int) -> None:
        """Acknowledge a start, but only once our input is matched to its publisher: before
        that, the episode's first measurement could pass us by. The sim repeats the start."""
        if self.input.get_publisher_count() == 0:
            return
        self.pub_ack.publish(proto.episode_event(proto.ACK, self.episode, start, frame_id=self.frame_id,
                                                 node=self.get_name(), role=proto.CONTROLLER))

    def on_fixation(self, msg: PointStamped) -> None:
        if not self.identity.admit(msg.header.frame_id, proto.FIXATION_TOPIC):
            return
        self.answer(msg.header.stamp, msg.point.x)

    def on_joint_states(self, msg: JointState) -> None:
        if not self.identity.admit(msg.header.frame_id, proto.JOINT_STATES_TOPIC):
            return
        try:
            state = proto.state_from_joint_states(msg)
        except ValueError:
            self.stats["measurements_rejected"] += 1
            return
        self.answer(msg.header.stamp, state)

    def answer(self, stamp, measurement) -> None:
        """Act on a measurement only if it can be the sim's next frame: stamped in the current
        episode, on its frame grid (start + k periods), newer than the last one answered and at
        most MAX_FRAMES_AHEAD periods after it, and finite. Anything else (a forged or garbled
        message) is counted and leaves the controller's state as it was. The measurement answered
        last, seen again with its stamp (the sim published its frame again: an answer was
        lost), gets the same force again without acting (`repeated`)."""
        t = proto.stamp_ns(stamp)
        if t < self.episode_start_ns or self.episode_start_ns < 0:
            self.stats["dropped_before_start"] += 1
            return
        if (t == self.last_answered_ns and self.last_force is not None
                and np.array_equal(measurement, self.last_measurement)):
            self.pub.publish(self.last_force)
            self.stats["repeated"] += 1
            return
        last = max(self.last_answered_ns, self.episode_start_ns - self.tau_ns)
        if ((t - self.episode_start_ns) % self.tau_ns or not last < t <= last + MAX_FRAMES_AHEAD * self.tau_ns
                or not np.all(np.isfinite(measurement))):
            self.stats["measurements_rejected"] += 1
            return
        if self.delayed:
            u = float(self.controller.act(measurement, frame=(t - self.episode_start_ns) // self.tau_ns))
        else:
            u = float(self.controller.act(measurement))
        out = WrenchStamped()
        out.header.stamp = stamp
        out.header.frame_id = self.frame_id
        out.wrench.force.x = u
        self.pub.publish(out)
        self.last_answered_ns, self.last_force, self.last_measurement = t, out, measurement
        self.stats["answered"] += 1
        per = self.stats["answered_per_episode"]
        per[str(self.episode)] = per.get(str(self.episode), 0) + 1

    def on_exit(self) -> None:
        """Write the reset/answer statistics to ``stats_path`` (used by the tests)."""
        path = self.get_parameter("stats_path").value
        if path:
            with open(path, "w") as f:
                json.dump({**self.stats, "foreign": self.identity.foreign}, f)


def run(name: str, make_controller, input_kind: str, args=None) -> int:
    """Run a ControllerNode process until Ctrl-C or SIGTERM."""
    return run_node(name, lambda: ControllerNode(name, make_controller, input_kind), args)
