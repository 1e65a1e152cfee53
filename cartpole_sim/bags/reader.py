"""Read the project's rosbag2 MCAP bags: decoded messages, per-episode numpy arrays, repair.

Works without a ROS install: messages are decoded from the schemas embedded in the file
(mcap_ros2). The MCAP file is read as a stream of records, so a file whose writer was killed
(no summary, maybe a torn last chunk) yields every message of its completed chunks;
``truncated`` then says so and ``repair()`` rebuilds a complete file and metadata.yaml.
"""
from __future__ import annotations

import glob
import os
from dataclasses import dataclass, field

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import StreamReader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap_ros2.decoder import DecoderFactory

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.bags.writer import RUN_METADATA, BagWriter


def mcap_files(path: str) -> list[str]:
    """The MCAP files of a bag directory (from metadata.yaml, else by name), or [path] for a file."""
    if os.path.isfile(path):
        return [path]
    meta = os.path.join(path, "metadata.yaml")
    if os.path.exists(meta):
        with open(meta) as f:
            info = yaml.safe_load(f)["rosbag2_bagfile_information"]
        return [os.path.join(path, os.path.basename(p)) for p in info["relative_file_paths"]]
    files = sorted(glob.glob(os.path.join(path, "*_[0-9]*.mcap")))
    if not files:
        raise FileNotFoundError(f"{path}: no metadata.yaml and no <name>_<N>.mcap file")
    return files


@dataclass
class RawMessage:
    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    channel_id: int


@dataclass
class Episode:
    """One episode's aligned trajectory: row k is frame k and the force that answered it."""

    index: int
    start_ns: int
    steps: int | None  # steps survived (None if the bag ends before the episode does)
    reason: str | None
    stamp_ns: np.ndarray  # (N,) frame stamps, sim time
    state: np.ndarray  # (N, 4) h, h', theta, theta'
    z: np.ndarray  # (N,) fixation estimate (NaN where not recorded)
    u: np.ndarray  # (N,) force answering the frame (NaN where not recorded)


@dataclass
class BagReader:
    path: str
    files: list[str] = field(init=False)
    truncated: bool = field(init=False, default=False)
    channels: dict[int, Channel] = field(init=False, default_factory=dict)
    schemas: dict[int, Schema] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.files = mcap_files(self.path)
        self._decoders: dict[int, object] = {}

    def raw_messages(self, topics=None):
        """Yield RawMessage for every message (of `topics`, if given) in file order."""
        want = set(topics) if topics else None
        self.truncated = False
        for path in self.files:
            saw_footer = False
            with open(path, "rb") as f:
                try:
                    for record in StreamReader(f).records:
                        if isinstance(record, Schema):
                            self.schemas[record.id] = record
                        elif isinstance(record, Channel):
                            self.channels[record.id] = record
                        elif isinstance(record, Message):
                            ch = self.channels[record.channel_id]
                            if want is None or ch.topic in want:
                                yield RawMessage(ch.topic, self.schemas[ch.schema_id].name,
                                                 record.log_time, record.publish_time, record.data,
                                                 record.channel_id)
                        elif isinstance(record, Footer):
                            saw_footer = True
                except (McapError, EOFError, ValueError, KeyError, OSError):
                    pass  # a torn record at the end of a killed writer's file
            self.truncated |= not saw_footer

    def run_info(self) -> dict[str, str]:
        """What ran, as the recorder wrote it when it opened the file (writer.RUN_METADATA: the
        graph's controller, sensor, l0, controller parameters such as its delay); {} for a bag
        recorded without it. Read from the file, so a killed recorder's bag has it too."""
        for path in self.files:
            with open(path, "rb") as f:
                try:
                    for record in StreamReader(f).records:
                        if isinstance(record, Metadata) and record.name == RUN_METADATA:
                            return dict(record.metadata)
                        if isinstance(record, Message):
                            break  # written before the first message, or not at all
                except (McapError, EOFError, ValueError, KeyError, OSError):
                    pass
        return {}

    def decode(self, raw: RawMessage):
        """The message of a RawMessage, decoded from its channel's embedded schema."""
        cid = raw.channel_id
        if cid not in self._decoders:
            self._decoders[cid] = DecoderFactory().decoder_for(
                "cdr", self.schemas[self.channels[cid].schema_id])
        return self._decoders[cid](raw.data)

    def messages(self, topics=None):
        """Yield (RawMessage, decoded message) pairs."""
        for raw in self.raw_messages(topics):
            yield raw, self.decode(raw)

    def info(self) -> dict:
        """Topics (type, count), duration [s], episodes, and whether the file was truncated."""
        topics: dict[str, dict] = {}
        events: dict[int, dict] = {}
        first = last = None
        for raw in self.raw_messages():  # one pass over the file
            if raw.topic == proto.EPISODE_TOPIC:
                _add_episode_event(events, self.decode(raw))
            t = topics.setdefault(raw.topic, {"type": raw.type, "count": 0})
            t["count"] += 1
            first = raw.log_time_ns if first is None else min(first, raw.log_time_ns)
            last = raw.log_time_ns if last is None else max(last, raw.log_time_ns)
        for ch in self.channels.values():  # topics registered but never written
            topics.setdefault(ch.topic, {"type": self.schemas[ch.schema_id].name, "count": 0})
        return {"path": self.path, "topics": topics,
                "duration_s": (last - first) / 1e9 if first is not None else 0.0,
                "episodes": len(events), "messages": sum(t["count"] for t in topics.values()),
                "truncated": self.truncated}

    def episode_events(self) -> dict[int, dict]:
        """episode index -> {'start_ns', 'steps', 'reason'} from /cartpole/episode."""
        events: dict[int, dict] = {}
        for _, msg in self.messages([proto.EPISODE_TOPIC]):
            _add_episode_event(events, msg)
        return events

    def episodes(self) -> list[Episode]:
        """Per-episode (stamp, state, z, u) arrays aligned on frame stamps."""
        all_events: dict[int, dict] = {}
        frames: dict[int, np.ndarray] = {}
        z: dict[int, float] = {}
        u: dict[int, float] = {}
        topics = [proto.EPISODE_TOPIC, proto.JOINT_STATES_TOPIC, proto.FIXATION_TOPIC, proto.FORCE_TOPIC]
        for raw, msg in self.messages(topics):  # one pass over the file
            stamp = proto.stamp_ns(msg.header.stamp)
            if raw.topic == proto.EPISODE_TOPIC:
                _add_episode_event(all_events, msg)
            elif raw.topic == proto.JOINT_STATES_TOPIC:
                frames[stamp] = proto.state_from_joint_states(msg)
            elif raw.topic == proto.FIXATION_TOPIC:
                z[stamp] = msg.point.x
            else:
                u.setdefault(stamp, msg.wrench.force.x)  # the first answer is the one applied
        events = {k: v for k, v in sorted(all_events.items()) if v["start_ns"] is not None}
        starts = [v["start_ns"] for v in events.values()]
        stamps = np.array(sorted(frames), dtype=np.int64)
        out = []
        for n, (index, ev) in enumerate(events.items()):
            end = starts[n + 1] if n + 1 < len(starts) else np.iinfo(np.int64).max
            sel = stamps[(stamps >= ev["start_ns"]) & (stamps < end)]
            out.append(Episode(
                index=index, start_ns=ev["start_ns"], steps=ev["steps"], reason=ev["reason"],
                stamp_ns=sel,
                state=np.array([frames[s] for s in sel]).reshape(-1, 4),
                z=np.array([z.get(s, np.nan) for s in sel]),
                u=np.array([u.get(s, np.nan) for s in sel])))
        return out


def _add_episode_event(events: dict[int, dict], msg) -> None:
    """Fold one decoded /cartpole/episode message into events (a repeated start is one)."""
    for status in msg.status:
        if status.name != proto.EPISODE_STATUS_NAME:
            continue
        values = {kv.key: kv.value for kv in status.values}
        ep = events.setdefault(int(values["episode"]), {"start_ns": None, "steps": None, "reason": None})
        if status.message == proto.START:
            ep["start_ns"] = proto.stamp_ns(msg.header.stamp)
        elif status.message == proto.END:
            ep["steps"], ep["reason"] = int(values["steps"]), values["reason"]


def repair(bag_dir: str) -> dict:
    """Rebuild a killed recorder's bag: a complete MCAP file and metadata.yaml.

    The damaged file is kept beside it as ``<file>.damaged``. Returns what was recovered:
    messages per topic and whether the original was truncated.
    """
    files = mcap_files(bag_dir) if os.path.isdir(bag_dir) else None
    if not files:
        raise FileNotFoundError(f"{bag_dir} is not a bag directory")
    reader = BagReader(bag_dir)
    raws = list(reader.raw_messages())
    run_info = reader.run_info()
    if not reader.truncated and os.path.exists(os.path.join(bag_dir, "metadata.yaml")):
        return {"repaired": False, "truncated": False, "recovered": len(raws)}
    damaged = files[0] + ".damaged"
    os.replace(files[0], damaged)
    meta_path = os.path.join(bag_dir, "metadata.yaml")
    if os.path.exists(meta_path):
        os.remove(meta_path)
    writer = BagWriter(bag_dir, custom_data=run_info)
    for ch in reader.channels.values():
        qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "")) or []
        writer.add_topic(ch.topic, reader.schemas[ch.schema_id].name, qos, ch.metadata.get("topic_type_hash"))
    for r in raws:
        writer.write(r.topic, r.data, r.log_time_ns, r.publish_time_ns)
    writer.close()
    return {"repaired": True, "truncated": reader.truncated, "recovered": len(raws),
            "per_topic": dict(writer.counts), "damaged_file": damaged}

