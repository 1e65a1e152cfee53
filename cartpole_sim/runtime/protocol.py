"""The graph's wire protocol: topic names, QoS, stamps and the episode events.

Episode events travel on /cartpole/episode as diagnostic_msgs/DiagnosticArray (a standard
type, readable with ``ros2 topic echo``) holding one DiagnosticStatus named
``cartpole/episode`` whose ``message`` is ``start`` or ``end`` and whose key/values carry
``episode`` (1-based index) and, for ``end``, ``reason`` and ``steps`` (steps survived = reward).
The header stamp of a ``start`` event is the stamp of the episode's first frame.

Reset protocol (race-free in both modes):
1. The sim publishes ``start`` with the first frame's stamp s and publishes frame s only
   once every controller (``wait_for_controllers`` of them) has reset and said so with an
   ``ack`` event for that episode on /cartpole/episode_ack (same message type, values
   ``role`` = controller and ``node``), and so has every expected recorder
   (``recorders``, role = recorder) and every expected perception node (``perception_nodes``,
   role = perception: it acks once its input and output are matched, so the first frame is
   never published before the run's own perception can hear it, even where another graph's
   nodes on the domain already match the sim's topics); acks of nodes the sim does not expect
   change nothing. So no measurement of the new episode exists before every controller has reset. If the acks do
   not come within ``ack_timeout_s`` the sim goes on and counts an unacked start.
2. A controller resets on ``start`` and answers only measurements stamped >= s; if a
   ``start`` ever arrives after it answered a measurement stamped >= s, it counts a race.
Flow control with a recorder: a recorder publishes ``progress`` events on the ack topic
(value ``counts``: JSON of messages written per topic) every 10 frames and whenever its
counts changed in the last 20 ms. A lockstep sim told to expect ``recorders`` holds back a
frame while a recorder is more than ``flow_window`` frames behind, so the recorder's queues
never overflow; at the end every sim waits (up to ``ack_timeout_s``) until the recorders
hold every message it published, since undelivered samples die with its writers.

3. The sim accepts a force only if its header stamp equals the stamp of the frame it answers
   (lockstep: the frame awaiting its force; realtime: the current frame, once), so no command
   computed in one episode can act in the next: stamps are unique and increase across
   episodes. Any other force is counted (``stale_forces`` before the frame, ``future_forces``
   after it) and changes nothing the sim accepts next.
4. Handshakes are checked the same way: an ack counts only from a node that plays the role it
   claims in the graph (a controller publishes /cartpole/force, a recorder subscribes to it, a
   perception node publishes /cartpole/fixation),
   only for the current episode, and once per node; progress only from a recorder. Everything
   else is dropped and counted by kind (``handshakes_rejected`` in the sim's summary).
5. Before any of these checks, every node acts only on messages of its own run: each header's
   frame_id starts with the run's id (run_identity.py); a message of another run, or of none,
   is dropped and counted by topic (``foreign_messages`` in run_graph's summary).
"""
from __future__ import annotations

import os

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

NS = "/cartpole"
DEPTH_TOPIC = f"{NS}/camera/depth/image_raw"
COLOR_TOPIC = f"{NS}/camera/color/image_raw"
CAMERA_INFO_TOPIC = f"{NS}/camera/camera_info"
JOINT_STATES_TOPIC = f"{NS}/joint_states"
EPISODE_TOPIC = f"{NS}/episode"
EPISODE_ACK_TOPIC = f"{NS}/episode_ack"
FIXATION_TOPIC = f"{NS}/fixation"
FORCE_TOPIC = f"{NS}/force"
CLOCK_TOPIC = "/clock"

# Every topic of the graph and its type (what a recorder records by default).
TOPIC_TYPES = {
    CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
    JOINT_STATES_TOPIC: "sensor_msgs/msg/JointState",
    DEPTH_TOPIC: "sensor_msgs/msg/Image",
    COLOR_TOPIC: "sensor_msgs/msg/Image",
    CAMERA_INFO_TOPIC: "sensor_msgs/msg/CameraInfo",
    EPISODE_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
    EPISODE_ACK_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
    FIXATION_TOPIC: "geometry_msgs/msg/PointStamped",
    FORCE_TOPIC: "geometry_msgs/msg/WrenchStamped",
}

# The topics on which a lockstep frame published again (stepping.LockstepWait) repeats a stamp:
# the frame's images and joint states, and the fixation and force that answer them, each byte
# for byte as before. A recorder records such a repeat once.
RESENT_TOPICS = (DEPTH_TOPIC, COLOR_TOPIC, JOINT_STATES_TOPIC, FIXATION_TOPIC, FORCE_TOPIC)
CAMERA_FRAME = "camera_optical_frame"
CART_JOINT_NAME, POLE_JOINT_NAME = "cart_slider", "pole_hinge"
EPISODE_STATUS_NAME = "cartpole/episode"
START, END, ACK, PROGRESS = "start", "end", "ack", "progress"
CONTROLLER, RECORDER, PERCEPTION = "controller", "recorder", "perception"  # the roles that acknowledge starts

# Reliable, keep_last, volatile on both ends of every handshake topic (see
# shared notes: a best-effort publisher and a reliable subscriber never connect).
HANDSHAKE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
# A reader's history holds every message of its topic until the node takes it: on a domain two
# graphs share on purpose (--shared-domain) the other graph's too, which the run check drops
# only once taken. While a node is not run, a burst of them can evict one of this run's from a
# keep_last 100 history, and the lockstep then waits for a force that never comes (the
# parallel-graphs test lost one so, 53,409 foreign messages beside 574 frames, under CI load).
# The nodes of such a graph (SHARED_DOMAIN_ENV=1, set by the launcher) read with histories deep
# enough for many seconds of the other graph's traffic: ``reader_qos``.
SHARED_DOMAIN_ENV = "CARTPOLE_SHARED_DOMAIN"
SHARED_READER_DEPTH = 20_000  # joint states, fixations, forces: a few hundred bytes each
SHARED_IMAGE_READER_DEPTH = 1_000  # images: up to 120 kB each


def reader_qos(images: bool = False) -> QoSProfile:
    """The QoS a node's lockstep subscription reads with: HANDSHAKE_QOS, or, on a shared domain,
    the same with a deep history."""
    if os.environ.get(SHARED_DOMAIN_ENV) != "1":
        return HANDSHAKE_QOS
    return QoSProfile(history=HistoryPolicy.KEEP_LAST,
                      depth=SHARED_IMAGE_READER_DEPTH if images else SHARED_READER_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


EPISODE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# The live view (live/view_node.py) reads the graph best effort with a bounded history: a
# best-effort reader never sends acks, so a reliable writer never waits for it or resends to
# it, and what it cannot take in time is overwritten in its own history (counted as missed).
# 50 deep rides out the view's process not being run for a few frames on a loaded machine
# (keep_last 5 lost 109 of ~900 joint states beside a recorder under load 5 on 2 cores).
LIVE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
# Foxglove channels the live view derives (served over its WebSocket only, not ROS topics).
LIVE_NS = f"{NS}/live"
LIVE_Z_TRUE_CHANNEL = f"{LIVE_NS}/z_true"  # geometry_msgs/PointStamped, point.x = h + l0 sin(theta)
LIVE_Z_ERROR_CHANNEL = f"{LIVE_NS}/z_error"  # geometry_msgs/PointStamped, point.x = z_hat - z
LIVE_EVENTS_CHANNEL = f"{LIVE_NS}/events"  # foxglove.Log (JSON): episode starts and ends
LIVE_STATS_CHANNEL = f"{LIVE_NS}/stats"  # JSON: the live view's counters, once a second


def to_stamp(stamp_msg, ns: int):
    stamp_msg.sec, stamp_msg.nanosec = divmod(int(ns), 1_000_000_000)
    return stamp_msg


def stamp_ns(stamp_msg) -> int:
    return stamp_msg.sec * 1_000_000_000 + stamp_msg.nanosec


def state_from_joint_states(msg) -> np.ndarray:
    """[h, h', theta, theta'] from the sim's JointState (any object with name, position and
    velocity: an rclpy message or one decoded from a bag)."""
    names = list(msg.name)
    try:
        i, j = names.index(CART_JOINT_NAME), names.index(POLE_JOINT_NAME)
        state = np.array([msg.position[i], msg.velocity[i], msg.position[j], msg.velocity[j]], float)
    except (ValueError, IndexError) as e:
        raise ValueError(f"malformed joint states (names {names[:4]}): {e}") from None
    if not np.all(np.isfinite(state)):
        raise ValueError(f"non-finite joint states {state}")
    return state


def episode_event(kind: str, episode: int, stamp: int, frame_id: str = "", **values) -> DiagnosticArray:
    """A start/end/ack event as a DiagnosticArray; `frame_id` is the sender's run
    (run_identity.py); extra values are stored as strings."""
    msg = DiagnosticArray()
    to_stamp(msg.header.stamp, stamp)
    msg.header.frame_id = frame_id
    kv = [KeyValue(key="episode", value=str(int(episode)))]
    kv += [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    msg.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name=EPISODE_STATUS_NAME,
                                   message=kind, hardware_id="cartpole", values=kv)]
    return msg


def parse_episode_event(msg: DiagnosticArray) -> dict | None:
    """{'kind', 'episode', 'stamp_ns', other values...} or None if it is not an event."""
    for status in msg.status:
        if status.name == EPISODE_STATUS_NAME and status.message in (START, END, ACK, PROGRESS):
            out = {kv.key: kv.value for kv in status.values}
            try:
                out["episode"] = int(out["episode"])
            except (KeyError, ValueError):
                return None  # malformed: no episode index
            out["kind"] = status.message
            out["stamp_ns"] = stamp_ns(msg.header.stamp)
            return out
    return None
