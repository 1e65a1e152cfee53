"""Write a rosbag2 bag directory: ``metadata.yaml`` (version 9) and ``<name>_0.mcap``.

The MCAP file has the layout rosbag2_storage_mcap writes on Jazzy: profile ``ros2``, one
``ros2msg`` schema per type (full definition with dependencies), one ``cdr`` channel per topic
with ``offered_qos_profiles`` and ``topic_type_hash`` in its metadata, ``log_time`` = receive
time and ``publish_time`` = the publisher's source timestamp. Messages are written in chunks
(1 MiB by default), so a writer killed mid-run leaves every completed chunk readable;
``close()`` writes the summary and metadata.yaml (also copied into the file as the
``rosbag2`` metadata record).

``custom_data`` (string keys and values: the graph's controller, sensor, l0, delay, ...) goes into
metadata.yaml's ``custom_data``, as rosbag2 keeps it, and also into a ``cartpole_run`` metadata
record written when the file is opened, so a bag whose recorder was killed still says what ran.
"""
from __future__ import annotations

import os

import yaml
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from cartpole_sim.bags import msgdefs

RUN_METADATA = "cartpole_run"  # the MCAP metadata record of the run's custom_data
INFINITE = {"sec": 9223372036, "nsec": 854775807}
ROS_DISTRO = "jazzy"


def qos_dict(history="keep_last", depth=10, reliability="reliable", durability="volatile",
             liveliness="automatic") -> dict:
    """One offered QoS profile in the version 9 metadata form."""
    return {"history": history, "depth": depth, "reliability": reliability, "durability": durability,
            "deadline": dict(INFINITE), "lifespan": dict(INFINITE), "liveliness": liveliness,
            "liveliness_lease_duration": dict(INFINITE), "avoid_ros_namespace_conventions": False}


def qos_yaml(profiles: list[dict]) -> str:
    return yaml.safe_dump(profiles, sort_keys=False).strip() if profiles else ""


def bag_file_name(bag_dir: str, index: int = 0) -> str:
    return f"{os.path.basename(os.path.normpath(bag_dir))}_{index}.mcap"


def metadata_dict(file_name: str, topics: dict[str, dict], counts: dict[str, int],
                  start_ns: int, end_ns: int, custom_data: dict[str, str] | None = None) -> dict:
    """rosbag2_bagfile_information, version 9, for one MCAP file.

    topics: name -> {"type", "offered_qos_profiles" (list of dicts), "type_description_hash"}.
    """
    total = sum(counts.get(t, 0) for t in topics)
    duration = max(0, end_ns - start_ns) if total else 0
    start = start_ns if total else 0
    return {"rosbag2_bagfile_information": {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": t["type"], "serialization_format": "cdr",
                                "offered_qos_profiles": t["offered_qos_profiles"],
                                "type_description_hash": t["type_description_hash"]},
             "message_count": counts.get(name, 0)}
            for name, t in topics.items()],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total}],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ROS_DISTRO,
    }}


def write_metadata(bag_dir: str, meta: dict) -> str:
    path = os.path.join(bag_dir, "metadata.yaml")
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        yaml.safe_dump(meta, f, sort_keys=False)
    os.replace(tmp, path)  # atomic: a reader never sees half a metadata.yaml
    return path


class BagWriter:
    """Writes serialized (CDR) messages into a new rosbag2 MCAP bag directory."""

    def __init__(self, bag_dir: str, chunk_size: int = 1 << 20, compression: str = "none",
                 custom_data: dict[str, str] | None = None) -> None:
        if os.path.exists(os.path.join(bag_dir, "metadata.yaml")) or (
                os.path.isdir(bag_dir) and any(f.endswith(".mcap") for f in os.listdir(bag_dir))):
            raise FileExistsError(f"bag {bag_dir} already exists; choose another name")
        if compression not in ("none", "zstd", "lz4"):
            raise ValueError(f"compression must be none, zstd or lz4, got {compression!r}")
        custom_data = dict(custom_data or {})
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in custom_data.items()):
            raise ValueError(f"custom_data maps strings to strings, got {custom_data!r}")
        os.makedirs(bag_dir, exist_ok=True)
        self.bag_dir = bag_dir
        self.file_name = bag_file_name(bag_dir)
        self.path = os.path.join(bag_dir, self.file_name)
        self._file = open(self.path, "wb")
        self._mcap = Writer(self._file, chunk_size=chunk_size,
                            compression={"none": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                                         "lz4": CompressionType.LZ4}[compression])
        self._mcap.start(profile=Profile.ROS2, library="visual_cartpole")
        self.custom_data = custom_data
        if custom_data:
            self._mcap.add_metadata(RUN_METADATA, custom_data)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.topics: dict[str, dict] = {}
        self.counts: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns = 0
        self.closed = False

    def add_topic(self, name: str, type_name: str, offered_qos_profiles: list[dict] | None = None,
                  type_description_hash: str | None = None) -> None:
        """Register a topic (once) with its type, offered QoS and type hash."""
        if name in self._channels:
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._mcap.register_schema(
                name=type_name, encoding=SchemaEncoding.ROS2,
                data=msgdefs.ros2msg_schema(type_name).encode())
        qos = offered_qos_profiles if offered_qos_profiles is not None else [qos_dict()]
        thash = type_description_hash or msgdefs.type_hash(type_name)
        self._channels[name] = self._mcap.register_channel(
            topic=name, message_encoding=MessageEncoding.CDR, schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": qos_yaml(qos), "topic_type_hash": thash})
        self.topics[name] = {"type": type_name, "offered_qos_profiles": qos,
                             "type_description_hash": thash}
        self.counts[name] = 0

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        seq = self.counts[topic]
        self._mcap.add_message(channel_id=self._channels[topic], log_time=int(log_time_ns),
                               data=bytes(data), publish_time=int(publish_time_ns or log_time_ns),
                               sequence=seq)
        self.counts[topic] = seq + 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = int(log_time_ns)
        self.end_ns = max(self.end_ns, int(log_time_ns))

    def metadata(self) -> dict:
        return metadata_dict(self.file_name, self.topics, self.counts, self.start_ns or 0, self.end_ns,
                             self.custom_data)

    def close(self) -> str:
        """Finish the MCAP file and write metadata.yaml; returns its path."""
        if self.closed:
            return os.path.join(self.bag_dir, "metadata.yaml")
        meta = self.metadata()
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(meta, sort_keys=False)})
        self._mcap.finish()
        self._file.close()
        self.closed = True
        return write_metadata(self.bag_dir, meta)
