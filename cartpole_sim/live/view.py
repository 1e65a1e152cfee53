"""Live view of the running graph over the Foxglove WebSocket protocol: the plain part (no ROS).

``LiveView`` takes every message as the serialized CDR bytes DDS delivered (raw subscriptions,
as the recorder takes them) and logs it unchanged on a Foxglove channel of the same topic with
the type's ``ros2msg`` schema (cartpole_sim/bags/msgdefs.py, the definitions the bags embed)
and ``cdr`` encoding, so Foxglove decodes sensor_msgs/Image, CameraInfo, JointState,
geometry_msgs/PointStamped and WrenchStamped natively. Beside them it derives:

- ``/cartpole/live/z_true`` (geometry_msgs/PointStamped, cdr): point.x = h + l0 sin(theta) from
  each joint state, header stamped with the frame's stamp: the true z that
  ``/cartpole/fixation`` (z-hat, the same type) estimates, so one plot of ``.point.x`` shows both;
- ``/cartpole/live/z_error`` (PointStamped): point.x = z-hat - z for each fixation, matched to
  its frame by stamp (the perception error);
- ``/cartpole/live/events`` (foxglove.Log, JSON): each episode start and end as a line of text;
- ``/cartpole/live/stats`` (JSON, once a second): the counters below.

What it reads, and when (the node, cartpole_sim/live/view_node.py): /cartpole/episode from
the start; every other topic only once the graph runs (the first episode event or reset ack)
and only while some client subscribes to a channel that needs it (``needed_topics``). So the
sim's start-up never counts it among the readers it waits for, and without clients it reads
nothing but the episode events.

Drop policy (nothing here can make the sim wait):

1. DDS: the node reads best effort with keep_last 50 (``protocol.LIVE_QOS``), so a reliable
   writer never waits for it nor resends to it; a message it takes too late is overwritten in
   its own history. ``received`` counts what arrived, ``missed`` the frames lost on the way:
   every frame topic carries one message a frame, stamped on the 20 ms grid of sim time
   (contiguous across episodes), so a gap in the stamps while subscribed is a lost message.
2. Images and camera info are forwarded at most ``image_rate_hz`` per topic (default 30 Hz,
   0 = every frame): a screen shows no more, and a lockstep run publishes hundreds a second.
   The rest are counted in ``throttled``. Everything else is forwarded every message.
3. Per client, the Foxglove SDK queues outgoing messages in a bounded outbox
   (``message_backlog_size``, default 1024); when a slow client lets it fill, the oldest queued
   message is dropped for that client only and logging never blocks. The SDK does not count
   these drops; it logs "outbox for client ... full" at most every 30 s, which the node counts
   (``slow_client_warnings``). A client that disconnects costs nothing further.

Nothing is decoded or logged for a channel no client subscribes to.
"""
from __future__ import annotations

import json
import math
import time
from collections import OrderedDict
from typing import Callable, Protocol

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.bags import msgdefs
from cartpole_sim.plant.fixation import fixation_depth
from cartpole_sim.plant.model import CONTROL_PERIOD_S
from cartpole_sim.runtime.run_identity import RunIdentity, header_of
from cartpole_sim.live.cdr import cdr_header_stamp, encode_point_stamped, parse_joint_positions, parse_point_stamped

DEFAULT_PORT = 8765
DEFAULT_IMAGE_RATE_HZ = 30.0
# What the live view serves by default: every topic of the graph but the clock and the
# handshake acks (protocol noise to a viewer).
DEFAULT_TOPICS = tuple(t for t in proto.TOPIC_TYPES if t not in (proto.CLOCK_TOPIC, proto.EPISODE_ACK_TOPIC))
RATE_CAPPED = (proto.DEPTH_TOPIC, proto.COLOR_TOPIC, proto.CAMERA_INFO_TOPIC)
# Topics with one message a frame, header-stamped with the frame's stamp (gaps = lost messages).
FRAME_TOPICS = (proto.JOINT_STATES_TOPIC, proto.DEPTH_TOPIC, proto.COLOR_TOPIC, proto.CAMERA_INFO_TOPIC,
                proto.FIXATION_TOPIC, proto.FORCE_TOPIC)
FRAME_NS = round(CONTROL_PERIOD_S * 1e9)  # the control period tau [ns]
POINT_STAMPED = "geometry_msgs/msg/PointStamped"
Z_HISTORY = 256  # frames whose true z is kept to match a later fixation

# foxglove.Log in its JSON encoding (https://docs.foxglove.dev/docs/sdk/schemas/log); the Log
# panel reads it.
LOG_SCHEMA = {
    "title": "foxglove.Log", "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"}, "name": {"type": "string"},
        "file": {"type": "string"}, "line": {"type": "integer"},
    },
}
LOG_INFO, LOG_WARNING = 2, 3
STATS_SCHEMA = {"title": "cartpole.LiveViewStats", "type": "object"}


class Channel(Protocol):
    """What LiveView needs of a Foxglove channel (foxglove.Channel has it)."""

    def log(self, msg: bytes, *, log_time: int | None = None) -> None: ...

    def has_sinks(self) -> bool: ...


# make_channel(topic, schema_name, schema_encoding, schema_data, message_encoding) -> Channel
ChannelFactory = Callable[[str, str, str, bytes, str], Channel]


class LiveView:
    """Forward the graph's serialized messages to Foxglove channels and derive z, z error and
    events (see the module's docstring). ``on_message(topic, data)`` for every message DDS
    delivers; ``stats()`` the counters; ``publish_stats()`` once a second."""

    def __init__(self, make_channel: ChannelFactory, fixation_m: float, topics=DEFAULT_TOPICS,
                 image_rate_hz: float = DEFAULT_IMAGE_RATE_HZ, time_ns: Callable[[], int] = time.time_ns,
                 monotonic: Callable[[], float] = time.monotonic, run_id: str = "") -> None:
        if not 0.0 < fixation_m <= 1.0:
            raise ValueError(f"fixation l0 must be in (0, 1] m, got {fixation_m}")
        if not image_rate_hz >= 0.0:
            raise ValueError(f"image_rate_hz must be >= 0 (0: every frame), got {image_rate_hz}")
        unknown = [t for t in topics if t not in proto.TOPIC_TYPES]
        if unknown:
            raise ValueError(f"unknown topics {unknown}; the graph's topics are {list(proto.TOPIC_TYPES)}")
        self.fixation_m = float(fixation_m)
        self.identity = RunIdentity(run_id)  # with a run id, another run's messages are dropped
        self.topics = list(topics)
        self.min_interval_s = 1.0 / image_rate_hz if image_rate_hz > 0 else 0.0
        self.time_ns, self.monotonic = time_ns, monotonic
        self.channels: dict[str, Channel] = {}
        for topic in self.topics:
            t = proto.TOPIC_TYPES[topic]
            self.channels[topic] = make_channel(topic, t, "ros2msg", msgdefs.ros2msg_schema(t).encode(), "cdr")
        point = msgdefs.ros2msg_schema(POINT_STAMPED).encode()
        self.z_true = make_channel(proto.LIVE_Z_TRUE_CHANNEL, POINT_STAMPED, "ros2msg", point, "cdr")
        self.z_error = make_channel(proto.LIVE_Z_ERROR_CHANNEL, POINT_STAMPED, "ros2msg", point, "cdr")
        self.events = make_channel(proto.LIVE_EVENTS_CHANNEL, "foxglove.Log", "jsonschema",
                                   json.dumps(LOG_SCHEMA).encode(), "json")
        self.stats_channel = make_channel(proto.LIVE_STATS_CHANNEL, STATS_SCHEMA["title"], "jsonschema",
                                          json.dumps(STATS_SCHEMA).encode(), "json")
        factory = DecoderFactory()
        self._decoders = {}
        for i, t in enumerate(sorted(set(proto.TOPIC_TYPES.values())), start=1):
            self._decoders[t] = factory.decoder_for(
                "cdr", Schema(id=i, name=t, encoding="ros2msg", data=msgdefs.ros2msg_schema(t).encode()))
        self._next_due: dict[str, float] = {}
        self._z_by_stamp: OrderedDict[int, float] = OrderedDict()  # frames awaiting their fixation
        self._z_hat_by_stamp: OrderedDict[int, tuple] = OrderedDict()  # fixations awaiting their frame
        self._events_seen: OrderedDict[tuple, bool] = OrderedDict()
        self.counts = {name: {t: 0 for t in self.topics} for name in ("received", "forwarded", "throttled",
                                                                        "missed", "undecodable")}
        self._last_stamp: dict[str, int | None] = {}
        self.derived = {"z_true": 0, "z_error": 0, "events": 0}
        self.clients: dict[int, set[int]] = {}  # client id -> subscribed channel ids
        self.clients_seen = 0
        self.clients_peak = 0
        self.slow_client_warnings = 0
        self.t_start = monotonic()

    # ---- messages -------------------------------------------------------------------------
    def decode(self, topic: str, data: bytes):
        return self._decoders[proto.TOPIC_TYPES[topic]](data)

    def of_this_run(self, topic: str, data: bytes) -> bool:
        """Whether a message is of the view's run (always, without a run id); if not, counted
        in ``foreign``. Every topic it serves has a header."""
        if not self.identity.run_id:
            return True
        try:
            _, frame_id = header_of(data)
        except ValueError:
            frame_id = ""
        return self.identity.admit(frame_id, topic)

    def on_message(self, topic: str, data: bytes) -> None:
        if topic not in self.channels or not self.of_this_run(topic, data):
            return
        self.counts["received"][topic] += 1
        if topic in FRAME_TOPICS:
            stamp = cdr_header_stamp(data)
            last = self._last_stamp.get(topic)
            if stamp is not None:
                if last is not None and stamp > last + FRAME_NS:
                    self.counts["missed"][topic] += (stamp - last) // FRAME_NS - 1
                if last is None or stamp > last:
                    self._last_stamp[topic] = stamp
        now_ns = self.time_ns()
        channel = self.channels[topic]
        if channel.has_sinks():
            if topic in RATE_CAPPED and self.min_interval_s:
                now = self.monotonic()
                if now < self._next_due.get(topic, 0.0):
                    self.counts["throttled"][topic] += 1
                else:
                    self._next_due[topic] = now + self.min_interval_s
                    self._forward(topic, channel, data, now_ns)
            else:
                self._forward(topic, channel, data, now_ns)
        try:
            if topic == proto.JOINT_STATES_TOPIC:
                self._on_joint_states(data, now_ns)
            elif topic == proto.FIXATION_TOPIC:
                self._on_fixation(data, now_ns)
            elif topic == proto.EPISODE_TOPIC:
                self._on_episode(data, now_ns)
        except Exception:  # malformed CDR or fields: the raw message was still forwarded
            self.counts["undecodable"][topic] += 1

    def _forward(self, topic: str, channel: Channel, data: bytes, now_ns: int) -> None:
        channel.log(bytes(data), log_time=now_ns)
        self.counts["forwarded"][topic] += 1

    def _on_joint_states(self, data: bytes, now_ns: int) -> None:
        if not (self.z_true.has_sinks() or self.z_error.has_sinks()):
            return
        stamp, frame_id, positions = parse_joint_positions(data)
        h, theta = positions[proto.CART_JOINT_NAME], positions[proto.POLE_JOINT_NAME]  # KeyError: malformed
        if not (math.isfinite(h) and math.isfinite(theta)):
            raise ValueError(f"non-finite joint positions {h}, {theta}")
        z = fixation_depth(h, theta, self.fixation_m)
        if self.z_true.has_sinks():
            self.z_true.log(encode_point_stamped(stamp, frame_id, z), log_time=now_ns)
            self.derived["z_true"] += 1
        pending = self._z_hat_by_stamp.pop(stamp, None)
        if pending is not None:  # its fixation came first
            self._log_error(stamp, *pending, z, now_ns)
        else:
            _remember(self._z_by_stamp, stamp, z)

    def _on_fixation(self, data: bytes, now_ns: int) -> None:
        if not self.z_error.has_sinks():
            return
        stamp, frame_id, z_hat = parse_point_stamped(data)
        if not math.isfinite(z_hat):
            return
        z = self._z_by_stamp.pop(stamp, None)
        if z is None:  # its frame's joint state not seen yet (or lost): matched when it comes
            _remember(self._z_hat_by_stamp, stamp, (frame_id, z_hat))
        else:
            self._log_error(stamp, frame_id, z_hat, z, now_ns)

    def _log_error(self, stamp: int, frame_id: str, z_hat: float, z: float, now_ns: int) -> None:
        self.z_error.log(encode_point_stamped(stamp, frame_id, z_hat - z), log_time=now_ns)
        self.derived["z_error"] += 1

    def _on_episode(self, data: bytes, now_ns: int) -> None:
        if not self.events.has_sinks():
            return
        event = proto.parse_episode_event(self.decode(proto.EPISODE_TOPIC, data))
        if event is None or event["kind"] not in (proto.START, proto.END):
            return
        key = (event["kind"], event["episode"], event["stamp_ns"])
        if key in self._events_seen:  # the sim repeats an unacknowledged start
            return
        _remember(self._events_seen, key, True)
        text, level = event_text(event)
        sec, nsec = divmod(now_ns, 1_000_000_000)
        self.events.log(json.dumps({"timestamp": {"sec": sec, "nsec": nsec}, "level": level, "message": text,
                                    "name": "cartpole_sim", "file": "", "line": 0}).encode(), log_time=now_ns)
        self.derived["events"] += 1

    # ---- what to read ----------------------------------------------------------------------
    def needed_topics(self) -> set[str]:
        """The topics some client needs now: those whose channels are subscribed, joint states
        for the true z, and fixations too for the error. (/cartpole/episode is read always.)"""
        need = {t for t, c in self.channels.items() if c.has_sinks()}
        if self.z_true.has_sinks() or self.z_error.has_sinks():
            need.add(proto.JOINT_STATES_TOPIC)
        if self.z_error.has_sinks():
            need.add(proto.FIXATION_TOPIC)
        need &= set(self.topics)
        need.discard(proto.EPISODE_TOPIC)
        return need

    def reading(self, topic: str, on: bool) -> None:
        """The node started or stopped reading `topic`: a gap across that is no lost message."""
        self._last_stamp[topic] = None

    # ---- clients and counters -------------------------------------------------------------
    def on_subscribe(self, client_id: int, channel_id: int) -> None:
        if client_id not in self.clients:
            self.clients[client_id] = set()
            self.clients_seen += 1
        self.clients[client_id].add(channel_id)
        self.clients_peak = max(self.clients_peak, len(self.clients))

    def on_unsubscribe(self, client_id: int, channel_id: int) -> None:
        subs = self.clients.get(client_id)
        if subs is not None:
            subs.discard(channel_id)
            if not subs:
                del self.clients[client_id]

    def stats(self) -> dict:
        return {**{k: dict(v) for k, v in self.counts.items()}, "foreign": dict(self.identity.foreign),
                "derived": dict(self.derived),
                "clients_now": len(self.clients), "clients_seen": self.clients_seen,
                "clients_peak": self.clients_peak, "slow_client_warnings": self.slow_client_warnings,
                "image_rate_hz": 1.0 / self.min_interval_s if self.min_interval_s else 0.0,
                "uptime_s": self.monotonic() - self.t_start}

    def publish_stats(self) -> None:
        if self.stats_channel.has_sinks():
            self.stats_channel.log(json.dumps(self.stats()).encode(), log_time=self.time_ns())


def _remember(d: OrderedDict, key, value) -> None:
    d[key] = value
    while len(d) > Z_HISTORY:
        d.popitem(last=False)


def event_text(event: dict) -> tuple[str, int]:
    """A readable line and a foxglove.Log level for an episode start or end event."""
    t = event["stamp_ns"] / 1e9
    if event["kind"] == proto.START:
        return f"episode {event['episode']} start (sim t = {t:.2f} s)", LOG_INFO
    reason, steps = event.get("reason", "?"), event.get("steps", "?")
    level = LOG_INFO if reason == "max_steps" else LOG_WARNING
    return f"episode {event['episode']} end: {reason} after {steps} steps (reward {steps}; sim t = {t:.2f} s)", level
