"""Which run a message belongs to: a per-run token in every header's frame_id.

Exclusive domains (domains.py) keep two graphs apart; this keeps them apart even when they do
meet (a user who puts two graphs on one domain on purpose, a tool publishing on the topics).
Every node of a graph gets the run's ``run_id`` (``new_run_id()``: ``run_`` and 12 hex digits)
and stamps it as a frame prefix, the multi-robot convention of tf: a message with no frame of
its own carries ``<run_id>``, a camera image ``<run_id>/camera_optical_frame``. A node acts
only on messages of its own run; any other is dropped and counted by topic (``foreign``), and
the run's summary reports the counts (``foreign_messages``).

A node with an empty run_id (started by hand, outside run_graph) stamps the bare frames and
accepts every message, as before run identities existed.

/clock (rosgraph_msgs/Clock) has no header; no node of the graph acts on it, and the recorder
records a clock only once a joint state of its own run with the same time has come
(``ClockGate``).
"""
from __future__ import annotations

import secrets
import struct

RUN_PREFIX = "run_"


def new_run_id() -> str:
    return RUN_PREFIX + secrets.token_hex(6)


def run_of(frame_id: str) -> str:
    """The run part of a frame id: the text before its first '/'."""
    return frame_id.split("/", 1)[0]


class RunIdentity:
    """A node's run: the frame ids it stamps and the check on what it receives."""

    def __init__(self, run_id: str = "") -> None:
        if "/" in run_id:
            raise ValueError(f"run_id must not contain '/', got {run_id!r}")
        self.run_id = run_id
        self.foreign: dict[str, int] = {}

    def frame(self, child: str = "") -> str:
        """The frame id to stamp: '<run_id>/<child>', '<run_id>', or child alone without a run."""
        if not self.run_id:
            return child
        return f"{self.run_id}/{child}" if child else self.run_id

    def admit(self, frame_id: str, topic: str) -> bool:
        """Whether a message stamped `frame_id` on `topic` is of this run; if not, counted."""
        if not self.run_id or run_of(frame_id) == self.run_id:
            return True
        self.foreign[topic] = self.foreign.get(topic, 0) + 1
        return False

    def count(self, topic: str) -> None:
        self.foreign[topic] = self.foreign.get(topic, 0) + 1

    @property
    def foreign_total(self) -> int:
        return sum(self.foreign.values())


def header_of(data: bytes) -> tuple[int, str]:
    """(stamp [ns], frame_id) of a serialized message (little-endian CDR) that starts with a
    std_msgs/Header: every type of the graph but /clock."""
    if len(data) < 16 or data[1] != 1:
        raise ValueError("not little-endian CDR")
    sec, nsec, n = struct.unpack_from("<iII", data, 4)
    if n < 1 or 16 + n > len(data):
        raise ValueError("bad frame_id length")
    return sec * 1_000_000_000 + nsec, data[16:16 + n - 1].decode(errors="replace")


def clock_stamp(data: bytes) -> int:
    """The time [ns] of a serialized rosgraph_msgs/Clock."""
    if len(data) < 12 or data[1] != 1:
        raise ValueError("not little-endian CDR")
    sec, nsec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nsec


class ClockGate:
    """Which /clock messages are this run's, for the recorder: /clock has no header, so a clock
    counts as the run's only if a joint state of the run carries the same stamp (the sim
    publishes both for every frame, the clock first; either may arrive first). A clock waits
    (at most `limit` of them) for its joint state; one that no joint state of the run claims,
    or a second clock of one stamp, is counted as foreign. Plain: the recorder feeds it."""

    def __init__(self, identity: RunIdentity, topic: str = "/clock", limit: int = 64) -> None:
        self.identity, self.topic, self.limit = identity, topic, limit
        self.pending: dict[int, object] = {}  # stamp [ns] -> clock awaiting its joint state
        self.claimed: dict[int, None] = {}  # joint-state stamps whose clock has not come yet

    def clock(self, stamp_ns: int, item):
        """A clock of `stamp_ns` came: `item` if it is to be recorded now (its joint state came
        first), else None (held, or counted as foreign)."""
        if stamp_ns in self.claimed:
            del self.claimed[stamp_ns]
            return item
        if stamp_ns in self.pending:
            self.identity.count(self.topic)
            return None
        self.pending[stamp_ns] = item
        while len(self.pending) > self.limit:  # never claimed: the oldest goes
            self.pending.pop(next(iter(self.pending)))
            self.identity.count(self.topic)
        return None

    def joint_state(self, stamp_ns: int):
        """A joint state of the run with `stamp_ns` came: the clock to record now, or None (not
        come yet: it will be recorded on arrival). A held clock older than it is foreign:
        the run's joint states come in stamp order."""
        item = self.pending.pop(stamp_ns, None)
        if item is None:
            self.claimed[stamp_ns] = None
            while len(self.claimed) > self.limit:
                self.claimed.pop(next(iter(self.claimed)))
        for old in [s for s in self.pending if s < stamp_ns]:
            self.pending.pop(old)
            self.identity.count(self.topic)
        return item
