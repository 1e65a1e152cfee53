"""ROS 2 node around cartpole_sim.simulation.Simulation.

Publishes frames (JointState, /clock and, as asked, depth and RGB Images with CameraInfo),
episode events, and steps on /cartpole/force in one of two modes:

- ``lockstep``: frame k is published, and the sim steps when the force stamped with frame k's
  stamp arrives. Timeout policy: if no such force arrives within ``lockstep_timeout_s`` of
  wall time, the sim applies 0 N for that period, counts a timeout and warns.
- ``realtime``: the sim steps every 0.02 s of wall time (deadline-driven: a late wake-up
  steps every period that has passed), holding the latest accepted force (zero-order hold,
  reset to 0 N at each episode start). A step whose frame got no answer in time counts as a
  late command; a step taken more than a period after its deadline as a missed period.

With ``episodes`` > 0 the node exits after that many episodes, writing a JSON summary to
``summary_path`` if set; ``progress_path``, if set, holds {"episodes", "steps"} after every
episode (for progress bars). See protocol.py for the reset protocol.
"""
from __future__ import annotations

import json
import os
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

from . import protocol as proto
from .camera import CameraConfig
from .episode import MAX_STEPS
from .model import POLE_MODELS, CartpoleParams, check_fixation
from .process import run_node
from .simulation import REJECTED, Simulation

MODES = ("lockstep", "realtime")
START_REPEAT_S = 0.5  # an unacknowledged episode start is published again after this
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
    def __init__(self) -> None:
        super().__init__("cartpole_sim")
        P = Parameter.Type
        declared = {
            "mode": ("lockstep", P.STRING), "fixation": (1.0, P.DOUBLE),
            "pole_model": ("point_mass", P.STRING), "seed": (0, P.INTEGER),
            "episodes": (0, P.INTEGER), "images": ("none", P.STRING),
            "force_limit": (10.0, P.DOUBLE), "absurd_force": (1.0e4, P.DOUBLE),
            "substeps": (20, P.INTEGER), "lockstep_timeout_s": (1.0, P.DOUBLE),
            "startup_timeout_s": (60.0, P.DOUBLE), "depth_noise_std": (0.0, P.DOUBLE),
            "rgb_noise_std": (0.0, P.DOUBLE), "shadows": (False, P.BOOL),
            "summary_path": ("", P.STRING), "progress_path": ("", P.STRING), "wait_for_controllers": (1, P.INTEGER),
            "ack_timeout_s": (2.0, P.DOUBLE),
            "recorders": (0, P.INTEGER), "flow_window": (50, P.INTEGER),
            "joint_state_subscribers": (1, P.INTEGER), "depth_subscribers": (0, P.INTEGER),
            "color_subscribers": (0, P.INTEGER),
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
        params = CartpoleParams(pole_model=g("pole_model"), force_limit_n=g("force_limit"))
        fixation = check_fixation(g("fixation"), params)
        camera = CameraConfig(depth_noise_std_m=g("depth_noise_std"), rgb_noise_std=g("rgb_noise_std"),
                              shadows=g("shadows"))
        self.sim = Simulation(params, fixation, camera, seed=g("seed"), substeps=g("substeps"),
                              render=IMAGES[g("images")], absurd_force_n=g("absurd_force"))
        self.episodes_wanted = g("episodes")
        self.summary_path = g("summary_path")
        self.progress_path = g("progress_path")  # {"episodes", "steps"} after every episode
        self.lockstep_timeout_s = g("lockstep_timeout_s")
        self.startup_timeout_s = g("startup_timeout_s")
        self.wait_for_controllers = g("wait_for_controllers")
        self.ack_timeout_s = g("ack_timeout_s")
        self.recorders = g("recorders")  # lockstep flow control: recorders whose progress we await
        # the graph is assembled once this many nodes (perception or oracle, recorders) hear us
        self.joint_state_subscribers = g("joint_state_subscribers")
        self.image_subscribers = {"depth": g("depth_subscribers"), "rgb": g("color_subscribers")}
        self.flow_window = g("flow_window")  # frames a recorder may lag behind
        self.recorded: dict[str, dict] = {}  # recorder name -> messages it wrote per topic
        self.finishing = False  # episodes done; waiting for the recorders to hold everything
        self.finish_wall = 0.0
        self.held_frame = False  # a frame held back for a lagging recorder
        self.recorder_stalled = False  # a recorder fell silent: frames go on without waiting for it
        self.role_nodes: dict[str, set[str]] = {proto.CONTROLLER: set(), proto.RECORDER: set()}
        self.handshakes_rejected = {"malformed": 0, "unknown_node": 0, "other_episode": 0, "duplicate": 0}
        self.held_since = 0.0
        self.tau_ns = int(round(params.control_period_s * 1e9))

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
        self.create_subscription(WrenchStamped, proto.FORCE_TOPIC, self.on_force, q)
        self.sub_ack = self.create_subscription(DiagnosticArray, proto.EPISODE_ACK_TOPIC, self.on_ack,
                                                proto.EPISODE_QOS)
        self.acks: set[str] = set()
        self.awaiting_acks = False  # between an episode's start event and its first frame
        self.start_wall = self.start_published_wall = 0.0
        self.camera_info = camera_info_msg(camera)

        self.now_ns = 0  # sim time of the current frame
        self.episode_start_ns = 0
        self.awaiting_ns: int | None = None  # lockstep: stamp of the frame awaiting its force
        self.frame_wall = 0.0
        self.held_force = 0.0  # realtime: zero-order hold
        self.answered_ns = -1  # realtime: stamp of the newest accepted force
        self.results: list[dict] = []
        self.published: dict[str, int] = {}  # messages published per topic
        self.latencies_s: list[float] = []  # wall time from a frame's publication to its force
        self.lags_s: list[float] = []  # realtime: how late each step was taken [s]
        self.next_deadline = 0.0  # realtime: wall time of the next step
        self.episode_wall = 0.0  # wall time of the current episode's first frame
        self.stepping_wall_s = 0.0  # wall time spent in episodes (not waiting for resets)
        self.stats = {"stale_forces": 0, "future_forces": 0, "lockstep_timeouts": 0, "late_commands": 0,
                      "missed_periods": 0, "unacked_starts": 0, "frames_held_for_recorder": 0,
                      "recorder_stalls": 0}
        self.done = False
        self.exit_code = 0
        self.t_begin = self.t_first_frame = None
        self.started = False
        self._last_warn = 0.0
        self.create_timer(0.05, self.on_watchdog)
        if self.mode == "realtime":
            self.rt_timer = self.create_timer(params.control_period_s, self.on_tick)
        self.t_begin = time.monotonic()
        self.get_logger().info(
            f"mode={self.mode} fixation={fixation} pole={params.pole_model} images={g('images')} "
            f"episodes={self.episodes_wanted or 'unlimited'}; waiting for {self.wait_for_controllers} "
            f"publisher(s) on {proto.FORCE_TOPIC}")

    # ---- frames and episodes -------------------------------------------------------------
    def publish_frame(self) -> None:
        frame = self.sim.observe()
        stamp = to_time(self.now_ns)
        self.pub_clock.publish(Clock(clock=stamp))
        self.count(proto.CLOCK_TOPIC)
        js = JointState()
        js.header.stamp = stamp
        js.name = [proto.CART_JOINT_NAME, proto.POLE_JOINT_NAME]
        js.position = [float(frame.state[0]), float(frame.state[2])]
        js.velocity = [float(frame.state[1]), float(frame.state[3])]
        js.effort = [float(self.sim.last_force_n), 0.0]  # force over the last period
        if frame.depth is not None or frame.rgb is not None:
            self.camera_info.header.stamp = stamp
            self.pub_info.publish(self.camera_info)
            self.count(proto.CAMERA_INFO_TOPIC)
        if frame.depth is not None:
            m = image_msg(frame.depth, "32FC1")
            m.header.stamp = stamp
            self.pub_depth.publish(m)
            self.count(proto.DEPTH_TOPIC)
        if frame.rgb is not None:
            m = image_msg(frame.rgb, "rgb8")
            m.header.stamp = stamp
            self.pub_color.publish(m)
            self.count(proto.COLOR_TOPIC)
        self.frame_wall = time.monotonic()
        if self.mode == "lockstep":
            self.awaiting_ns = self.now_ns
        # Joint states last: the true-z perception and the oracle controller answer them.
        self.pub_joints.publish(js)
        self.count(proto.JOINT_STATES_TOPIC)

    def count(self, topic: str) -> None:
        self.published[topic] = self.published.get(topic, 0) + 1

    def start_episode(self) -> None:
        self.sim.start_episode()
        self.episode_start_ns = self.now_ns
        self.held_force = 0.0
        self.acks.clear()
        self.awaiting_acks = True
        self.start_wall = time.monotonic()
        self.publish_start()
        # The first frame follows in on_ack (or in on_watchdog after ack_timeout_s).

    def publish_start(self) -> None:
        """(Re)publish the current episode's start; on_watchdog repeats it until acknowledged,
        in case an event or an ack was published before both ends had matched."""
        self.pub_episode.publish(proto.episode_event(proto.START, self.sim.episode, self.episode_start_ns))
        self.count(proto.EPISODE_TOPIC)
        self.start_published_wall = time.monotonic()

    def on_ack(self, msg: DiagnosticArray) -> None:
        event = proto.parse_episode_event(msg)
        if event is None or event["kind"] not in (proto.ACK, proto.PROGRESS):
            self.handshakes_rejected["malformed"] += 1
            return
        role, node = event.get("role", proto.CONTROLLER), event.get("node", "")
        if event["kind"] == proto.PROGRESS:
            role = proto.RECORDER
        if not self.plays_role(node, role):
            self.handshakes_rejected["unknown_node"] += 1
            return
        if event["kind"] == proto.PROGRESS:
            try:
                counts = {str(k): int(v) for k, v in json.loads(event.get("counts", "{}")).items()}
            except (ValueError, TypeError, AttributeError):
                self.handshakes_rejected["malformed"] += 1
                return
            self.recorded[node] = counts
            if self.recorder_stalled and self.recorders_caught_up():
                self.recorder_stalled = False
                self.get_logger().info("recorder caught up; holding frames for it again")
            if self.held_frame and self.recorders_caught_up():
                self.held_frame = False
                self.publish_frame()
            if self.finishing and not self.done and self.recorders_hold_everything():
                self.done = True
                self.write_summary()  # again: now with what the recorders hold
            return
        if event["episode"] != self.sim.episode:
            self.handshakes_rejected["other_episode"] += 1
            return
        if (role, node) in self.acks or not self.awaiting_acks:
            self.handshakes_rejected["duplicate"] += 1
            return
        self.acks.add((role, node))
        if self.all_acked():
            self.first_frame_after_acks()

    def plays_role(self, node: str, role: str) -> bool:
        """Whether a node named `node` is in the graph as `role` claims: a controller publishes
        /cartpole/force, a recorder subscribes to it (the graph is asked again only for a
        name not seen in that role before)."""
        if role not in (proto.CONTROLLER, proto.RECORDER):
            return False
        known = self.role_nodes[role]
        if node not in known:
            infos = (self.get_publishers_info_by_topic(proto.FORCE_TOPIC) if role == proto.CONTROLLER
                     else self.get_subscriptions_info_by_topic(proto.FORCE_TOPIC))
            known.update(i.node_name for i in infos)
        return node in known

    def all_acked(self) -> bool:
        """Every expected controller and recorder has acknowledged the current start."""
        roles = [role for role, _ in self.acks]
        return (roles.count(proto.CONTROLLER) >= self.wait_for_controllers
                and roles.count(proto.RECORDER) >= self.recorders)

    def first_frame_after_acks(self) -> None:
        self.awaiting_acks = False
        self.episode_wall = time.monotonic()
        self.publish_frame()
        if self.mode == "realtime":
            self.rt_timer.reset()  # phase the timer to this episode's first frame
            self.next_deadline = time.monotonic() + self.tau_ns / 1e9

    def end_episode(self, reason: str) -> None:
        self.stepping_wall_s += time.monotonic() - self.episode_wall
        steps = self.sim.steps
        s = self.sim.state
        self.results.append({"episode": self.sim.episode, "steps": steps, "reason": reason})
        self.pub_episode.publish(proto.episode_event(
            proto.END, self.sim.episode, self.now_ns, reason=reason, steps=steps,
            state=",".join(f"{v:.6g}" for v in s)))
        self.count(proto.EPISODE_TOPIC)
        self.get_logger().info(f"episode {self.sim.episode}: {steps} steps ({reason})")
        if self.progress_path:
            tmp = self.progress_path + ".tmp"
            with open(tmp, "w") as f:
                json.dump({"episodes": len(self.results), "steps": int(self.now_ns // self.tau_ns)}, f)
            os.replace(tmp, self.progress_path)
        if self.episodes_wanted and len(self.results) >= self.episodes_wanted:
            self.finish()
        else:
            self.start_episode()

    def recorded_counts(self, topic: str) -> list[int]:
        """Messages of `topic` each expected recorder has written (0 if not heard from)."""
        counts = [c.get(topic, 0) for c in self.recorded.values()]
        return counts + [0] * max(0, self.recorders - len(counts))

    def recorders_caught_up(self) -> bool:
        published = self.published.get(proto.JOINT_STATES_TOPIC, 0)
        return min(self.recorded_counts(proto.JOINT_STATES_TOPIC)) >= published - self.flow_window

    def recorders_hold_everything(self) -> bool:
        return all(min(self.recorded_counts(t)) >= n for t, n in self.published.items())

    def advance(self, force: float) -> None:
        reason = self.sim.step(force)
        self.warn_if_rejected(force)
        self.now_ns += self.tau_ns
        if reason is not None:
            self.end_episode(reason)
        elif (self.mode == "lockstep" and self.recorders and not self.recorder_stalled
              and not self.recorders_caught_up()):
            self.held_frame, self.held_since = True, time.monotonic()  # on_ack releases it
            self.stats["frames_held_for_recorder"] += 1
        else:
            self.publish_frame()

    # ---- inputs ----------------------------------------------------------------------------
    def on_force(self, msg: WrenchStamped) -> None:
        """Accept a force only for the frame it answers: in lockstep the frame awaiting its
        force, in realtime the current frame, once. Any other stamp is counted by kind, past
        (`stale_forces`) or future (`future_forces`), and changes nothing the sim accepts next."""
        stamp = proto.stamp_ns(msg.header.stamp)
        if self.done or self.finishing:
            return
        expected = self.awaiting_ns if self.mode == "lockstep" else self.now_ns
        if stamp != expected or (self.mode == "realtime" and stamp == self.answered_ns):
            self.stats["future_forces" if stamp > self.now_ns else "stale_forces"] += 1
            return
        self.latencies_s.append(time.monotonic() - self.frame_wall)
        if self.mode == "lockstep":
            self.awaiting_ns = None
            self.advance(msg.wrench.force.x)
        else:
            self.answered_ns = stamp
            # Checked (and counted) once on arrival; the held value is valid from then on.
            self.held_force, _ = self.sim.apply(msg.wrench.force.x)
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
        if self.done or self.finishing or self.awaiting_acks or not self.started:
            return
        tau = self.tau_ns / 1e9
        now = time.monotonic()
        # Deadline-driven: the OS may wake us late (49 ms gaps seen here even for a bare
        # sleep loop), so every period that has passed is stepped, holding the force, and the
        # sim keeps 50 Hz on average; a step taken more than a period after its deadline is
        # a missed period.
        while not self.done and not self.awaiting_acks and now >= self.next_deadline - tau / 2:
            lag = max(0.0, now - self.next_deadline)
            self.lags_s.append(lag)
            if lag > tau:
                self.stats["missed_periods"] += 1
            if self.answered_ns != self.now_ns:  # no answer to the last frame within its period
                self.stats["late_commands"] += 1
            self.next_deadline += tau
            self.advance(self.held_force)

    def on_watchdog(self) -> None:
        now = time.monotonic()
        if not self.started:
            n = self.count_publishers(proto.FORCE_TOPIC)
            # matched (not just discovered) readers: every controller and recorder hears the start
            if (n >= self.wait_for_controllers
                    and self.pub_episode.get_subscription_count() >= self.wait_for_controllers + self.recorders
                    and self.sub_ack.get_publisher_count() >= self.wait_for_controllers + self.recorders
                    and self.pub_joints.get_subscription_count() >= self.joint_state_subscribers
                    and all(p.get_subscription_count() >= self.image_subscribers[k]
                            for k, p in (("depth", self.pub_depth), ("rgb", self.pub_color)) if p is not None)):
                self.started = True
                self.t_first_frame = now
                self.get_logger().info("controller found; starting episodes")
                self.start_episode()
            elif now - self.t_begin > self.startup_timeout_s:
                self.get_logger().error(
                    f"no controller on {proto.FORCE_TOPIC} after {self.startup_timeout_s} s; exiting")
                self.exit_code = 3
                self.finish()
            return
        # the first start may wait for slow-starting nodes as long as the start-up does
        ack_timeout = self.startup_timeout_s if self.sim.episode == 1 else self.ack_timeout_s
        if self.awaiting_acks and now - self.start_published_wall > START_REPEAT_S:
            self.publish_start()
        if self.awaiting_acks and now - self.start_wall > ack_timeout:
            self.stats["unacked_starts"] += 1
            self.get_logger().warning(
                f"episode {self.sim.episode}: of {self.wait_for_controllers} controller(s) and "
                f"{self.recorders} recorder(s) only {sorted(self.acks)} acknowledged the start "
                f"within {ack_timeout} s; going on")
            self.first_frame_after_acks()
        if self.finishing and not self.done and now - self.finish_wall > self.ack_timeout_s:
            self.get_logger().warning(
                f"recorder holds {self.recorded} of {self.published} after {self.ack_timeout_s} s; exiting")
            self.done = True
            self.write_summary()
        if self.held_frame and now - self.held_since > self.ack_timeout_s:
            self.stats["recorder_stalls"] += 1
            self.get_logger().warning(
                f"recorder silent for {self.ack_timeout_s} s (frame {self.now_ns} ns; joint states "
                f"recorded {self.recorded_counts(proto.JOINT_STATES_TOPIC)} of "
                f"{self.published.get(proto.JOINT_STATES_TOPIC, 0)}); going on without waiting for it "
                f"until it catches up")
            self.held_frame, self.recorder_stalled = False, True
            self.publish_frame()
        if (self.mode == "lockstep" and self.awaiting_ns is not None
                and now - self.frame_wall > self.lockstep_timeout_s):
            self.stats["lockstep_timeouts"] += 1
            self.get_logger().warning(
                f"no force for frame {self.awaiting_ns} ns within {self.lockstep_timeout_s} s; applying 0 N")
            self.awaiting_ns = None
            self.advance(0.0)

    # ---- summary ---------------------------------------------------------------------------
    def summary(self) -> dict:
        wall = (time.monotonic() - self.t_first_frame) if self.t_first_frame else 0.0
        steps = [r["steps"] for r in self.results]
        total_steps = int(self.now_ns // self.tau_ns)
        c = self.sim.counters
        out = {
            "mode": self.mode, "fixation": self.sim.fixation_m, "pole_model": self.sim.params.pole_model,
            "images": sorted(self.sim.render), "episodes": len(steps),
            "mean_reward": float(np.mean(steps)) if steps else 0.0,
            "success_rate": float(np.mean([r["reason"] == MAX_STEPS for r in self.results])) if steps else 0.0,
            "steps": total_steps, "wall_s": wall,
            "steps_per_s": total_steps / wall if wall > 0 else 0.0,
            "forces_clamped": c.forces_clamped, "forces_rejected": c.forces_rejected,
            **self.stats, "handshakes_rejected": dict(self.handshakes_rejected),
            "published": self.published, "results": self.results,
            # messages the sim published that its recorders' last progress did not hold
            "recorder_missing": ({t: n - min(self.recorded_counts(t)) for t, n in self.published.items()}
                                 if self.recorders else {}),
        }
        if self.latencies_s:
            lat = np.array(self.latencies_s) * 1e3
            out["latency_ms"] = {"p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99)),
                                 "max": float(lat.max()), "mean": float(lat.mean())}
        # wall time inside episodes; the rest of wall_s is spent in reset handshakes
        out["stepping_wall_s"] = self.stepping_wall_s
        if self.mode == "realtime":
            out["achieved_rate_hz"] = total_steps / self.stepping_wall_s if self.stepping_wall_s else 0.0
            out["scheduler"] = "SCHED_FIFO" if os.sched_getscheduler(0) == os.SCHED_FIFO else "SCHED_OTHER"
            lag = np.array(self.lags_s or [0.0]) * 1e3
            out["step_lag_ms"] = {"p50": float(np.percentile(lag, 50)), "p99": float(np.percentile(lag, 99)),
                                  "max": float(lag.max())}
        return out

    def on_exit(self) -> None:
        if not self.done:  # interrupted: still say what was run
            self.finish()
        self.sim.close()

    def finish(self) -> None:
        if self.recorders and not self.finishing and self.exit_code == 0:
            self.finishing, self.finish_wall = True, time.monotonic()
            if not self.recorders_hold_everything():
                self.write_summary()
                return  # on_ack sets done once the recorders hold everything
        self.done = True
        self.write_summary()

    def write_summary(self) -> None:
        s = self.summary()
        if self.summary_path:
            with open(self.summary_path, "w") as f:
                json.dump(s, f, indent=1)
        self.get_logger().info(
            f"done: {s['episodes']} episodes, mean reward {s['mean_reward']:.1f}, "
            f"{s['steps_per_s']:.0f} steps/s")


def to_time(ns: int) -> Time:
    return proto.to_stamp(Time(), ns)


def main(args=None) -> int:
    return run_node("cartpole_sim", SimNode, args, until=lambda node: node.done)


if __name__ == "__main__":
    sys.exit(main())
