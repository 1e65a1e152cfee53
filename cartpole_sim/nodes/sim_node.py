"""ROS 2 node around cartpole_sim.plant.simulation.Simulation: parameters and topics wired to plain parts.

Publishes frames (JointState, /clock and, as asked, depth and RGB Images with CameraInfo),
episode events, and steps on /cartpole/force in one of two modes:

- ``lockstep``: frame k is published, and the sim steps when the force stamped with frame k's
  stamp arrives. Timeout policy: every 0.5 s without that force the frame is published again
  (a message lost on any hop costs a resend; the nodes answer a repeated stamp as they did the
  first time); if none arrives within ``lockstep_timeout_s`` of wall time, the sim applies 0 N
  for that period, counts a timeout and warns.
- ``realtime``: the sim steps every 0.02 s of wall time (deadline-driven: a late wake-up
  steps every period that has passed), holding the latest accepted force (zero-order hold,
  reset to 0 N at each episode start). A step whose frame got no answer in time counts as a
  late command; a step taken more than a period after its deadline as a missed period.

With ``episodes`` > 0 the node exits after that many episodes, writing a JSON summary to
``summary_path`` if set; ``progress_path``, if set, holds {"episodes", "steps"} after every
episode (for progress bars). See protocol.py for the reset protocol.

The logic lives in plain classes, tested without ROS (test/test_sim_parts.py): the reset
handshake (handshake.py), flow control with the recorders (recorder_flow.py), the frame clock
and both stepping modes (stepping.py), the counters and the summary (loop_stats.py) and the
timeouts (watchdog.py). This node declares the parameters, builds and publishes the messages,
answers the graph queries and logs.

Why one module of about 450 lines: each of its two dozen callbacks wires one ROS event (a
force, an ack, a timer, a recorder's progress) to one of those parts in a few lines; split, a
reader would follow one episode across files. None of the loop's logic is here.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.plant.camera import CameraConfig
from cartpole_sim.runtime.foreign_nodes import FOREIGN_NODES_EXIT, ForeignNodeCheck, parse_expected
from cartpole_sim.runtime.handshake import EpisodeHandshake
from cartpole_sim.runtime.loop_stats import LoopStats, RunInfo, write_json
from cartpole_sim.plant.model import POLE_MODELS, CartpoleParams, check_fixation
from cartpole_sim.runtime.process import run_node
from cartpole_sim.runtime.recorder_flow import RecorderFlow
from cartpole_sim.runtime.run_identity import RunIdentity
from cartpole_sim.plant.simulation import REJECTED, Simulation
from cartpole_sim.runtime.stepping import FrameClock, LockstepWait, RealtimeSchedule
from cartpole_sim.runtime.watchdog import Timeouts, Watchdog

MODES = ("lockstep", "realtime")
IMAGES = {"none": (), "depth": ("depth",), "rgb": ("rgb",), "both": ("depth", "rgb")}


def camera_info_msg(config: CameraConfig) -> CameraInfo:
    """CameraInfo of the cropped pinhole image (no distortion)."""
    K = config.K
    msg = CameraInfo()
    msg.header.frame_id = proto.CAMERA_FRAME
    msg.width, msg.height = config.width, config.height
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    msg.k = K.ravel().tolist()
    msg.r = np.eye(3).ravel().tolist()
    msg.p = np.hstack([K, np.zeros((3, 1))]).ravel().tolist()
    return msg


def image_msg(array: np.ndarray, encoding: str) -> Image:
    msg = Image()
    msg.header.frame_id = proto.CAMERA_FRAME
    msg.height, msg.width = array.shape[:2]
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = array.strides[0]
    msg.data = array.tobytes()
    return msg


class SimNode(Node):
    """The sim as a ROS node: parameters, topics and timers wired to the plain parts
    (handshake.py, recorder_flow.py, stepping.py, loop_stats.py, watchdog.py)."""

    def __init__(self) -> None:
        super().__init__("cartpole_sim")
        P = Parameter.Type
        declared = {
            "mode": ("lockstep", P.STRING), "fixation": (1.0, P.DOUBLE),
            "pole_model": ("point_mass", P.STRING), "seed": (0, P.INTEGER),
            "episodes": (0, P.INTEGER), "images": ("none", P.STRING),
            "force_limit": (10.0, P.DOUBLE), "force_duty": (1.0, P.DOUBLE), "absurd_force": (1.0e4, P.DOUBLE),
            "substeps": (20, P.INTEGER), "lockstep_timeout_s": (1.0, P.DOUBLE),
            "startup_timeout_s": (60.0, P.DOUBLE), "depth_noise_std": (0.0, P.DOUBLE),
            "rgb_noise_std": (0.0, P.DOUBLE), "shadows": (False, P.BOOL),
            "summary_path": ("", P.STRING), "progress_path": ("", P.STRING), "wait_for_controllers": (1, P.INTEGER),
            "ack_timeout_s": (2.0, P.DOUBLE),
            "recorders": (0, P.INTEGER), "flow_window": (50, P.INTEGER),
            "joint_state_subscribers": (1, P.INTEGER), "depth_subscribers": (0, P.INTEGER),
            "color_subscribers": (0, P.INTEGER),
            "run_id": ("", P.STRING), "graph_nodes": ("", P.STRING), "perception_nodes": (0, P.INTEGER),
        }
        for name, (default, kind) in declared.items():
            self.declare_parameter(name, default)
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        self.mode = g("mode")
        if self.mode not in MODES:
            raise ValueError(f"parameter mode must be one of {MODES}, got {self.mode!r}")
        if g("images") not in IMAGES:
            raise ValueError(f"parameter images must be one of {tuple(IMAGES)}, got {g('images')!r}")
        if g("pole_model") not in POLE_MODELS:
            raise ValueError(f"parameter pole_model must be one of {POLE_MODELS}, got {g('pole_model')!r}")
        params = CartpoleParams(pole_model=g("pole_model"), force_limit_n=g("force_limit"),
                                force_duty=g("force_duty"))
        fixation = check_fixation(g("fixation"), params)
        camera = CameraConfig(depth_noise_std_m=g("depth_noise_std"), rgb_noise_std=g("rgb_noise_std"),
                              shadows=g("shadows"))
        self.sim = Simulation(params, fixation, camera, seed=g("seed"), substeps=g("substeps"),
                              render=IMAGES[g("images")], absurd_force_n=g("absurd_force"))
        self.episodes_wanted = g("episodes")
        self.summary_path = g("summary_path")
        self.progress_path = g("progress_path")  # {"episodes", "steps"} after every episode
        self.wait_for_controllers = g("wait_for_controllers")
        self.recorders = g("recorders")  # lockstep flow control: recorders whose progress we await
        self.perception_nodes = g("perception_nodes")  # perception nodes whose start acks we await
        # the graph is assembled once this many nodes (perception or oracle, recorders) hear us
        self.joint_state_subscribers = g("joint_state_subscribers")
        self.image_subscribers = {"depth": g("depth_subscribers"), "rgb": g("color_subscribers")}
        # the run's token in every frame id, and the check on what comes in (run_identity.py)
        self.identity = RunIdentity(g("run_id"))
        # the guarded names of the nodes the launcher started: more of them on the domain at
        # start-up is another graph (foreign_nodes.py); empty: no check
        self.graph_nodes = parse_expected(g("graph_nodes"))
        self.foreign_check = (ForeignNodeCheck(self.graph_nodes, begin_s=time.monotonic())
                              if self.graph_nodes else None)
        self.foreign_nodes: dict[str, int] = {}

        self.clock = FrameClock(int(round(params.control_period_s * 1e9)))
        self.stats = LoopStats()
        self.handshake = EpisodeHandshake({proto.CONTROLLER: self.wait_for_controllers,
                                           proto.RECORDER: self.recorders,
                                           proto.PERCEPTION: self.perception_nodes}, self.nodes_in_role)
        self.flow = RecorderFlow(self.recorders, g("flow_window"), proto.JOINT_STATES_TOPIC)
        self.lockstep = LockstepWait(g("lockstep_timeout_s")) if self.mode == "lockstep" else None
        self.realtime = RealtimeSchedule(self.clock.period_s) if self.mode == "realtime" else None
        self.timeouts = Timeouts(startup_s=g("startup_timeout_s"), ack_s=g("ack_timeout_s"))
        self.watchdog = Watchdog(self.timeouts, self.handshake, self.flow, self.lockstep, self.stats,
                                 begin_s=time.monotonic())
        self.run_info = RunInfo(self.mode, self.sim.fixation_m, params.pole_model, tuple(self.sim.render))

        q = proto.HANDSHAKE_QOS
        self.pub_clock = self.create_publisher(Clock, proto.CLOCK_TOPIC, q)
        self.pub_joints = self.create_publisher(JointState, proto.JOINT_STATES_TOPIC, q)
        self.pub_episode = self.create_publisher(DiagnosticArray, proto.EPISODE_TOPIC, proto.EPISODE_QOS)
        self.pub_depth = self.pub_color = None
        if "depth" in self.sim.render:
            self.pub_depth = self.create_publisher(Image, proto.DEPTH_TOPIC, q)
        if "rgb" in self.sim.render:
            self.pub_color = self.create_publisher(Image, proto.COLOR_TOPIC, q)
        self.pub_info = self.create_publisher(CameraInfo, proto.CAMERA_INFO_TOPIC, q)
        self.create_subscription(WrenchStamped, proto.FORCE_TOPIC, self.on_force, proto.reader_qos())
        self.sub_ack = self.create_subscription(DiagnosticArray, proto.EPISODE_ACK_TOPIC, self.on_ack,
                                                proto.EPISODE_QOS)
        self.camera_info = camera_info_msg(camera)
        self.camera_info.header.frame_id = self.identity.frame(proto.CAMERA_FRAME)
        self.frame_id = self.identity.frame()
        self.last_frame: list = []  # (publisher, message) of the frame last published
        self.done = False
        self.exit_code = 0
        self._last_warn = 0.0
        self.create_timer(0.05, self.on_watchdog)
        if self.realtime is not None:
            self.rt_timer = self.create_timer(params.control_period_s, self.on_tick)
        self.get_logger().info(
            f"mode={self.mode} fixation={fixation} pole={params.pole_model} force_duty={params.force_duty:g} "
            f"images={g('images')} "
            f"episodes={self.episodes_wanted or 'unlimited'}; waiting for {self.wait_for_controllers} "
            f"publisher(s) on {proto.FORCE_TOPIC}")

    # ---- frames and episodes -------------------------------------------------------------
    def publish_frame(self) -> None:
        frame = self.sim.observe()
        stamp = to_time(self.clock.now_ns)
        self.pub_clock.publish(Clock(clock=stamp))
        self.flow.count(proto.CLOCK_TOPIC)
        js = JointState()
        js.header.stamp = stamp
        js.header.frame_id = self.frame_id
        js.name = [proto.CART_JOINT_NAME, proto.POLE_JOINT_NAME]
        js.position = [float(frame.state[0]), float(frame.state[2])]
        js.velocity = [float(frame.state[1]), float(frame.state[3])]
        js.effort = [float(self.sim.last_force_n), 0.0]  # force over the last period
        if frame.depth is not None or frame.rgb is not None:
            self.camera_info.header.stamp = stamp
            self.pub_info.publish(self.camera_info)
            self.flow.count(proto.CAMERA_INFO_TOPIC)
        # what a lockstep resend publishes again: the images and the joint states, in this order
        self.last_frame = []
        if frame.depth is not None:
            m = image_msg(frame.depth, "32FC1")
            m.header.stamp = stamp
            m.header.frame_id = self.camera_info.header.frame_id
            self.pub_depth.publish(m)
            self.flow.count(proto.DEPTH_TOPIC)
            self.last_frame.append((self.pub_depth, m))
        if frame.rgb is not None:
            m = image_msg(frame.rgb, "rgb8")
            m.header.stamp = stamp
            m.header.frame_id = self.camera_info.header.frame_id
            self.pub_color.publish(m)
            self.flow.count(proto.COLOR_TOPIC)
            self.last_frame.append((self.pub_color, m))
        self.last_frame.append((self.pub_joints, js))
        now = time.monotonic()
        self.stats.frame_published(now)
        if self.lockstep is not None:
            self.lockstep.frame_published(self.clock.now_ns, now)
        # Joint states last: the true-z perception and the oracle controller answer them.
        self.pub_joints.publish(js)
        self.flow.count(proto.JOINT_STATES_TOPIC)

    def start_episode(self) -> None:
        self.sim.start_episode()
        self.clock.begin_episode()
        if self.realtime is not None:
            self.realtime.begin_episode()
        self.handshake.begin(time.monotonic())
        self.publish_start()
        # The first frame follows in on_ack (or from the watchdog after the ack timeout).

    def publish_start(self) -> None:
        """(Re)publish the current episode's start; the watchdog repeats it until acknowledged,
        in case an event or an ack was published before both ends had matched."""
        self.pub_episode.publish(proto.episode_event(proto.START, self.sim.episode, self.clock.episode_start_ns,
                                                     frame_id=self.frame_id))
        self.flow.count(proto.EPISODE_TOPIC)
        self.handshake.start_published(time.monotonic())

    def on_ack(self, msg: DiagnosticArray) -> None:
        if not self.identity.admit(msg.header.frame_id, proto.EPISODE_ACK_TOPIC):
            return  # another run's (run_identity.py): counted, never a handshake
        event = proto.parse_episode_event(msg)
        if event is None or event["kind"] not in (proto.ACK, proto.PROGRESS):
            self.handshake.reject("malformed")
        elif event["kind"] == proto.PROGRESS:
            counts = self.handshake.progress(proto.RECORDER, event.get("node", ""), event.get("counts", "{}"))
            if counts is not None:
                self.on_progress(event.get("node", ""), counts)
        elif (self.handshake.ack(event.get("role", proto.CONTROLLER), event.get("node", ""),
                                 event["episode"], self.sim.episode)
              and self.handshake.complete):
            self.first_frame_after_acks()

    def on_progress(self, node: str, counts: dict[str, int]) -> None:
        outcome = self.flow.progress(node, counts)
        if outcome.recovered:
            self.get_logger().info("recorder caught up; holding frames for it again")
        if outcome.release_frame:
            self.publish_frame()
        if outcome.drained and not self.done:
            self.done = True
            self.write_summary()  # again: now with what the recorders hold

    def nodes_in_role(self, role: str) -> list[str]:
        """Names of the nodes in the graph in `role`: a controller publishes /cartpole/force,
        a recorder subscribes to it, a perception node publishes /cartpole/fixation."""
        if role == proto.PERCEPTION:
            infos = self.get_publishers_info_by_topic(proto.FIXATION_TOPIC)
        elif role == proto.CONTROLLER:
            infos = self.get_publishers_info_by_topic(proto.FORCE_TOPIC)
        else:
            infos = self.get_subscriptions_info_by_topic(proto.FORCE_TOPIC)
        return [i.node_name for i in infos]

    def first_frame_after_acks(self) -> None:
        self.handshake.end_wait()
        self.stats.episode_began(time.monotonic())
        self.publish_frame()
        if self.realtime is not None:
            self.rt_timer.reset()  # phase the timer to this episode's first frame
            self.realtime.phase(time.monotonic())

    def end_episode(self, reason: str) -> None:
        steps = self.sim.steps
        self.stats.episode_ended(time.monotonic(), self.sim.episode, steps, reason)
        self.pub_episode.publish(proto.episode_event(
            proto.END, self.sim.episode, self.clock.now_ns, frame_id=self.frame_id, reason=reason, steps=steps,
            state=",".join(f"{v:.6g}" for v in self.sim.state)))
        self.flow.count(proto.EPISODE_TOPIC)
        self.get_logger().info(f"episode {self.sim.episode}: {steps} steps ({reason})")
        if self.progress_path:
            write_json(self.progress_path, {"episodes": len(self.stats.results), "steps": self.clock.steps})
        if self.episodes_wanted and len(self.stats.results) >= self.episodes_wanted:
            self.finish()
        else:
            self.start_episode()

    def advance(self, force: float) -> None:
        reason = self.sim.step(force)
        self.warn_if_rejected(force)
        self.clock.advance()
        if reason is not None:
            self.end_episode(reason)
        elif self.lockstep is not None and self.flow.hold_next_frame(time.monotonic()):
            self.stats.count("frames_held_for_recorder")  # on_progress releases it
        else:
            self.publish_frame()

    # ---- inputs ----------------------------------------------------------------------------
    def on_force(self, msg: WrenchStamped) -> None:
        """Accept a force only for the frame it answers: in lockstep the frame awaiting its
        force, in realtime the current frame, once. Any other stamp is counted by kind, past
        (`stale_forces`) or future (`future_forces`), and changes nothing the sim accepts next."""
        if not self.identity.admit(msg.header.frame_id, proto.FORCE_TOPIC):
            return  # another run's force: counted, never applied
        stamp = proto.stamp_ns(msg.header.stamp)
        if self.done or self.flow.draining:
            return
        if self.lockstep is not None:
            dropped = self.lockstep.admit(stamp, self.clock.now_ns, force=msg.wrench.force.x)
        else:
            dropped = self.realtime.admit(stamp, self.clock.now_ns)
        if dropped is not None:
            self.stats.count(dropped)
            return
        self.stats.force_accepted(time.monotonic())
        if self.lockstep is not None:
            self.advance(msg.wrench.force.x)
        else:
            # Checked (and counted) once on arrival; the held value is valid from then on.
            self.realtime.hold(self.sim.apply(msg.wrench.force.x)[0])
            self.warn_if_rejected(msg.wrench.force.x)

    def warn_if_rejected(self, force) -> None:
        if self.sim.last_verdict != REJECTED:
            return
        now = time.monotonic()
        if now - self._last_warn > 1.0:  # throttled: a broken controller may flood us
            self.get_logger().warning(
                f"rejected force {force!r} N (non-finite or above absurd_force); applied 0 N "
                f"[{self.sim.counters.forces_rejected} rejected so far]")
            self._last_warn = now

    def on_tick(self) -> None:  # realtime mode: a timer of one period, phased at each episode start
        if self.done or self.flow.draining or self.handshake.awaiting or not self.watchdog.started:
            return
        now = time.monotonic()
        # Every period whose deadline has passed is stepped, holding the force (the OS may wake
        # us late: 49 ms gaps seen here even for a bare sleep loop).
        while not self.done and not self.handshake.awaiting:
            lag = self.realtime.next_step(now)
            if lag is None:
                break
            self.stats.realtime_step(lag, self.realtime.period_s, self.realtime.answered(self.clock.now_ns))
            self.advance(self.realtime.held_force_n)

    def on_watchdog(self) -> None:
        self.watchdog.check(time.monotonic(), self.sim.episode, self.done, self)

    # ---- what the watchdog asks (WatchdogActions) ------------------------------------------
    def graph_ready(self) -> bool:
        # matched (not just discovered) readers: every controller and recorder hears the start
        handshakers = self.wait_for_controllers + self.recorders + self.perception_nodes
        assembled = (self.count_publishers(proto.FORCE_TOPIC) >= self.wait_for_controllers
                     and self.pub_episode.get_subscription_count() >= handshakers
                     and self.sub_ack.get_publisher_count() >= handshakers
                     and self.pub_joints.get_subscription_count() >= self.joint_state_subscribers
                     and all(p.get_subscription_count() >= self.image_subscribers[k]
                             for k, p in (("depth", self.pub_depth), ("rgb", self.pub_color))
                             if p is not None))
        if not assembled or self.foreign_check is None:
            return assembled
        # another graph on the domain: wait until discovery has had time to name it
        verdict = self.foreign_check.verdict(time.monotonic(), self.get_node_names())
        if verdict is None:
            return False
        self.foreign_nodes = verdict
        return True

    def start_episodes(self) -> None:
        if self.foreign_nodes:
            self.get_logger().error(
                f"another graph is on this ROS domain: more nodes named {self.foreign_nodes} than "
                f"this graph started; refusing to start (exit code {FOREIGN_NODES_EXIT})")
            self.exit_code = FOREIGN_NODES_EXIT
            self.finish()
            return
        self.get_logger().info("controller found; starting episodes")
        self.start_episode()

    def give_up_startup(self) -> None:
        self.get_logger().error(
            f"no controller on {proto.FORCE_TOPIC} after {self.timeouts.startup_s} s; exiting")
        self.exit_code = 3
        self.finish()

    def repeat_start(self) -> None:
        self.publish_start()

    def go_on_unacked(self, timeout_s: float) -> None:
        self.get_logger().warning(
            f"episode {self.sim.episode}: of {self.wait_for_controllers} controller(s), "
            f"{self.recorders} recorder(s) and {self.perception_nodes} perception node(s) only {sorted(self.handshake.acks)} acknowledged the start "
            f"within {timeout_s} s; going on")
        self.first_frame_after_acks()

    def stop_draining(self) -> None:
        self.get_logger().warning(
            f"recorder holds {self.flow.recorded} of {self.flow.published} after {self.timeouts.ack_s} s; exiting")
        self.done = True
        self.write_summary()

    def go_on_without_recorder(self) -> None:
        self.get_logger().warning(
            f"recorder silent for {self.timeouts.ack_s} s (frame {self.clock.now_ns} ns; joint states "
            f"recorded {self.flow.recorded_counts(proto.JOINT_STATES_TOPIC)} of "
            f"{self.flow.published.get(proto.JOINT_STATES_TOPIC, 0)}); going on without waiting for it "
            f"until it catches up")
        self.publish_frame()

    def resend_frame(self, stamp_ns: int) -> None:
        """Publish the awaited frame again, unchanged (not counted for the recorders' flow
        control: they record a stamp once)."""
        self.get_logger().warning(
            f"no force for frame {stamp_ns} ns within {self.lockstep.resend_s} s; publishing it again",
            throttle_duration_sec=1.0)
        for pub, msg in self.last_frame:
            pub.publish(msg)

    def step_without_force(self, stamp_ns: int) -> None:
        self.get_logger().warning(
            f"no force for frame {stamp_ns} ns within {self.lockstep.timeout_s} s; applying 0 N")
        self.advance(0.0)

    # ---- summary ---------------------------------------------------------------------------
    def summary(self) -> dict:
        c = self.sim.counters
        out = self.stats.summary(time.monotonic(), self.run_info, self.clock.steps, c.forces_clamped,
                                 c.forces_rejected, self.handshake.rejected, self.flow.published,
                                 self.flow.missing())
        out["run_id"] = self.identity.run_id
        out["foreign"] = dict(self.identity.foreign)  # messages of other runs, by topic
        if self.foreign_nodes:
            out["foreign_nodes"] = self.foreign_nodes
        return out

    def on_exit(self) -> None:
        if not self.done:  # interrupted: still say what was run
            self.finish()
        self.sim.close()

    def finish(self) -> None:
        if self.exit_code == 0 and self.flow.begin_drain(time.monotonic()):
            self.write_summary()
            return  # on_progress sets done once the recorders hold everything
        self.done = True
        self.write_summary()

    def write_summary(self) -> None:
        s = self.summary()
        if self.summary_path:
            write_json(self.summary_path, s, indent=1)
        self.get_logger().info(
            f"done: {s['episodes']} episodes, mean reward {s['mean_reward']:.1f}, "
            f"{s['steps_per_s']:.0f} steps/s")


def to_time(ns: int) -> Time:
    return proto.to_stamp(Time(), ns)


def main(args=None) -> int:
    return run_node("cartpole_sim", SimNode, args, until=lambda node: node.done)


if __name__ == "__main__":
    sys.exit(main())
