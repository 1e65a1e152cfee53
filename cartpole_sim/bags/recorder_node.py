"""Recorder node: records topics as serialized messages into a rosbag2 MCAP bag.

Parameters: ``bag`` (the bag directory to create), ``topics`` (default: every topic of the
graph, protocol.TOPIC_TYPES), ``chunk_size`` (bytes), ``compression`` (none | zstd | lz4),
``ready_timeout_s``, ``run_id`` (run_graph sets it: only messages of that run are recorded,
the others counted; run_identity.py), ``stats_path`` (counts written there at exit, JSON).
A frame the lockstep sim published again (its force was late or lost) is recorded once.
It takes part in the reset protocol: it acknowledges each episode start
on /cartpole/episode_ack, the first one only once every recorded topic has a publisher (or
``ready_timeout_s`` has passed), so a sim told to expect its ack never publishes a frame
before the recorder can hear it; every 10 frames it reports its progress, which a lockstep
sim uses for flow control and, at the end, to know the bag holds all it published
(protocol.py). SIGINT and SIGTERM close the bag (summary and
metadata.yaml); after a SIGKILL, bag_info.py --repair rebuilds it from the completed chunks.

Receive times (MCAP log_time) and publish times (the publisher's source timestamp) are the
middleware's wall-clock stamps.
"""
from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from cartpole_sim.plant.model import CONTROL_PERIOD_S
from cartpole_sim.runtime import protocol as proto
from cartpole_sim.runtime.process import run_node
from cartpole_sim.runtime.run_identity import ClockGate, RunIdentity, clock_stamp, header_of
from cartpole_sim.bags.msgdefs import split_type
from cartpole_sim.bags.writer import INFINITE, BagWriter, qos_dict

PROGRESS_EVERY = 10  # frames between progress events (the sim's flow control)
# Deep enough to ride out a burst while the bag file is written.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def _message_class(type_name: str):
    pkg, kind, name = split_type(type_name)
    module = __import__(f"{pkg}.{kind}", fromlist=[name])
    return getattr(module, name)


def _duration(d) -> dict:
    ns = d.nanoseconds
    if ns >= 0x7FFFFFFFFFFFFFFF or ns < 0:
        return dict(INFINITE)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offered_qos(profile) -> dict:
    """A publisher's QoSProfile in the rosbag2 version 9 metadata form."""
    def name(policy) -> str:  # HistoryPolicy.KEEP_LAST -> "keep_last", as rosbag2 writes it
        return policy.name.lower() if hasattr(policy, "name") else "unknown"

    d = qos_dict(history=name(profile.history), depth=profile.depth,
                 reliability=name(profile.reliability), durability=name(profile.durability),
                 liveliness=name(profile.liveliness))
    d["deadline"], d["lifespan"] = _duration(profile.deadline), _duration(profile.lifespan)
    d["liveliness_lease_duration"] = _duration(profile.liveliness_lease_duration)
    return d


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("cartpole_recorder")
        self.declare_parameter("bag", "")
        self.declare_parameter("topics", list(proto.TOPIC_TYPES))
        self.declare_parameter("chunk_size", 1 << 20)
        self.declare_parameter("compression", "none")
        self.declare_parameter("ready_timeout_s", 30.0)
        self.declare_parameter("run_id", "")
        self.declare_parameter("stats_path", "")
        # a JSON object of strings: what ran (the graph writes it; bags/writer.py custom_data)
        self.declare_parameter("custom_data", "{}")
        self.identity = RunIdentity(self.get_parameter("run_id").value)
        self.clock_gate = ClockGate(self.identity, proto.CLOCK_TOPIC)
        bag = self.get_parameter("bag").value
        if not bag:
            raise ValueError("parameter bag (the bag directory to create) is required")
        topics = list(self.get_parameter("topics").value)
        unknown = [t for t in topics if t not in proto.TOPIC_TYPES]
        if unknown:
            raise ValueError(f"unknown topics {unknown}; the graph's topics are {list(proto.TOPIC_TYPES)}")
        try:
            custom_data = json.loads(self.get_parameter("custom_data").value)
        except json.JSONDecodeError as e:
            raise ValueError(f"parameter custom_data must be a JSON object of strings: {e}") from None
        if not isinstance(custom_data, dict):
            raise ValueError("parameter custom_data must be a JSON object of strings")
        self.writer = BagWriter(bag, chunk_size=self.get_parameter("chunk_size").value,
                                compression=self.get_parameter("compression").value, custom_data=custom_data)
        self.topics = topics
        self.ready_timeout_s = self.get_parameter("ready_timeout_s").value
        self.t_start = time.monotonic()
        self.ready = False
        self.subs = {}
        self.last_recorded: dict[str, tuple[int, bytes]] = {}  # per RESENT_TOPICS topic: (stamp, data)
        self.repeats: dict[str, int] = {}  # per topic, repeats not recorded (``repeated``)
        for topic in topics:
            cls = _message_class(proto.TOPIC_TYPES[topic])
            self.subs[topic] = self.create_subscription(cls, topic, self._callback(topic), RECORD_QOS, raw=True)
        self.matched_since: float | None = None
        if proto.EPISODE_TOPIC not in topics:  # still needed for the acks
            self.create_subscription(DiagnosticArray, proto.EPISODE_TOPIC, self._callback(None),
                                     RECORD_QOS, raw=True)
        self.pub_ack = self.create_publisher(DiagnosticArray, proto.EPISODE_ACK_TOPIC, proto.EPISODE_QOS)
        self.pending_start: tuple[int, int] | None = None
        self.create_timer(0.05, self.check_ready)
        self.reported_total = -1
        self.create_timer(CONTROL_PERIOD_S, self.report_progress)  # also when idle: the sim's last frames
        self.get_logger().info(f"recording {len(topics)} topics into {bag}")

    def _callback(self, topic):
        def on_message(data: bytes, info: dict) -> None:
            if not self.of_this_run(topic or proto.EPISODE_TOPIC, data, info) or self.repeated(topic, data):
                return
            if topic is not None:
                self.record(topic, data, info)
            if topic in (None, proto.EPISODE_TOPIC):
                self.on_episode(data)
        return on_message

    def of_this_run(self, topic: str, data: bytes, info: dict) -> bool:
        """Whether to take a message: every message of this run, none of another (counted). A
        clock is held until the run's joint state of its stamp shows it is the run's."""
        if not self.identity.run_id:
            return True
        try:
            if topic == proto.CLOCK_TOPIC:
                held = self.clock_gate.clock(clock_stamp(data), (data, info))
                if held is not None:
                    self.record(topic, *held)
                return False  # recorded now or on its joint state's arrival, not by the caller
            stamp, frame_id = header_of(data)
        except ValueError:
            self.identity.count(topic)  # not even a header: nobody's
            return False
        if not self.identity.admit(frame_id, topic):
            return False
        if topic == proto.JOINT_STATES_TOPIC and proto.CLOCK_TOPIC in self.subs:
            held = self.clock_gate.joint_state(stamp)
            if held is not None:
                self.record(proto.CLOCK_TOPIC, *held)
        return True

    def repeated(self, topic: str | None, data: bytes) -> bool:
        """The message just recorded on a frame topic (protocol.RESENT_TOPICS), byte for byte,
        again: a frame the sim published again and its answers. Counted in ``repeated``, not
        recorded twice; a different message with the same stamp (a stale force) is recorded."""
        if topic not in proto.RESENT_TOPICS:
            return False
        try:
            stamp, _ = header_of(data)
        except ValueError:
            return False  # recorded as it came (of_this_run let it through: no run id)
        last = self.last_recorded.get(topic)
        if last is not None and last[0] == stamp and last[1] == data:
            self.repeats[topic] = self.repeats.get(topic, 0) + 1
            return True
        self.last_recorded[topic] = (stamp, data)
        return False

    def record(self, topic: str, data: bytes, info: dict) -> None:
        if topic not in self.writer.topics:
            pubs = self.get_publishers_info_by_topic(topic)
            qos = [offered_qos(p.qos_profile) for p in pubs]
            thash = str(pubs[0].topic_type_hash) if pubs else None
            self.writer.add_topic(topic, proto.TOPIC_TYPES[topic], qos, thash)
        received = info.get("received_timestamp") or time.time_ns()
        self.writer.write(topic, data, received, info.get("source_timestamp") or received)
        if topic == proto.JOINT_STATES_TOPIC and self.writer.counts[topic] % PROGRESS_EVERY == 0:
            self.report_progress()

    def report_progress(self) -> None:
        """Tell the sim how many messages of each topic are in the bag (its flow control).

        Only a change in the other topics' counts is news: the progress event itself lands in
        the bag on /cartpole/episode_ack, and counting it would make every report trigger the
        next (a 50 Hz stream of them that kept the final drain from ever going quiet)."""
        total = sum(n for t, n in self.writer.counts.items() if t != proto.EPISODE_ACK_TOPIC)
        if total == self.reported_total:
            return
        self.reported_total = total
        self.pub_ack.publish(proto.episode_event(
            proto.PROGRESS, 0, 0, frame_id=self.identity.frame(), node=self.get_name(), role=proto.RECORDER,
            counts=json.dumps(self.writer.counts)))

    def on_episode(self, data: bytes) -> None:
        event = proto.parse_episode_event(deserialize_message(data, DiagnosticArray))
        if event is not None and event["kind"] == proto.START:
            self.pending_start = (event["episode"], event["stamp_ns"])
            self.check_ready()

    def check_ready(self) -> None:
        if not self.ready:
            now = time.monotonic()
            missing = [t for t, sub in self.subs.items() if sub.get_publisher_count() == 0]
            if not missing and self.matched_since is None:
                self.matched_since = now
            # matched here; give the writers' side of each match a moment to complete too
            settled = self.matched_since is not None and now - self.matched_since > 0.2
            if not settled and now - self.t_start < self.ready_timeout_s:
                return
            if missing:
                self.get_logger().warning(f"no publisher yet on {missing}; recording what comes")
            self.ready = True
        if self.pending_start is not None:
            episode, stamp = self.pending_start
            self.pending_start = None
            self.pub_ack.publish(proto.episode_event(proto.ACK, episode, stamp, frame_id=self.identity.frame(),
                                                     node=self.get_name(), role=proto.RECORDER))

    def drain(self, executor, quiet_s: float = 0.3, limit_s: float = 10.0) -> None:
        """Keep taking messages until none has come for quiet_s (at most limit_s)."""
        if not executor.context.ok():
            return
        t_end = time.monotonic() + limit_s
        last, t_last = -1, time.monotonic()
        while time.monotonic() < t_end and time.monotonic() - t_last < quiet_s:
            executor.spin_once(timeout_sec=0.05)
            n = sum(self.writer.counts.values())
            if n != last:
                last, t_last = n, time.monotonic()

    def on_exit(self) -> None:
        stats_path = self.get_parameter("stats_path").value
        if stats_path:
            with open(stats_path, "w") as f:
                json.dump({"recorded": self.writer.counts, "repeated": self.repeats,
                           "foreign": self.identity.foreign}, f)
        path = self.writer.close()
        counts = ", ".join(f"{t}: {n}" for t, n in self.writer.counts.items())
        print(f"cartpole_recorder: closed {path} ({counts})", file=sys.stderr)


def main(args=None) -> int:
    # The SingleThreadedExecutor hands raw callbacks the message info (publish times); the
    # EventsExecutor of Jazzy does not.
    return run_node("cartpole_recorder", RecorderNode, args, executor=SingleThreadedExecutor)


if __name__ == "__main__":
    sys.exit(main())
