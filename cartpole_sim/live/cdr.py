"""The few little-endian CDR messages the live view reads and writes per frame, without rclpy:
decoding a whole message with mcap_ros2 costs 25-50 us, reading the fields needed a few."""
from __future__ import annotations

import struct


def encode_point_stamped(stamp_ns: int, frame_id: str, x: float, y: float = 0.0, z: float = 0.0) -> bytes:
    """geometry_msgs/msg/PointStamped as little-endian CDR (what rclpy's serialize_message
    writes): encapsulation header, int32 sec, uint32 nanosec, string frame_id, pad to 8, 3 x float64."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    name = frame_id.encode() + b"\0"
    body = struct.pack("<iII", sec, nsec, len(name)) + name
    body += b"\0" * (-len(body) % 8)
    return b"\x00\x01\x00\x00" + body + struct.pack("<ddd", x, y, z)


def cdr_header_stamp(data: bytes) -> int | None:
    """The header stamp [ns] of a serialized message whose first field is a std_msgs/Header
    (little-endian CDR: int32 sec, uint32 nanosec after the 4-byte encapsulation), without
    decoding the rest (an image); None if it cannot be one."""
    if len(data) < 12 or data[1] != 1:
        return None
    sec, nsec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nsec if sec >= 0 and nsec < 1_000_000_000 else None


class _Cdr:
    """A little-endian CDR reader over a serialized message (alignment from the byte after the
    4-byte encapsulation header), for the few fields the live view needs per frame: decoding a
    whole message with mcap_ros2 costs 25-50 us, this a few."""

    __slots__ = ("data", "pos")

    def __init__(self, data: bytes) -> None:
        if len(data) < 8 or data[1] != 1:
            raise ValueError("not little-endian CDR")
        self.data, self.pos = data, 4

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def u32(self) -> int:
        self.align(4)
        (v,) = struct.unpack_from("<I", self.data, self.pos)
        self.pos += 4
        return v

    def string(self) -> str:
        n = self.u32()
        if n < 1 or self.pos + n > len(self.data):
            raise ValueError("bad string length")
        v = self.data[self.pos:self.pos + n - 1].decode()
        self.pos += n
        return v

    def f64s(self) -> tuple:
        n = self.u32()
        self.align(8)
        v = struct.unpack_from(f"<{n}d", self.data, self.pos)
        self.pos += 8 * n
        return v

    def header(self) -> tuple[int, str]:
        sec, nsec = struct.unpack_from("<iI", self.data, 4)
        self.pos = 12
        return sec * 1_000_000_000 + nsec, self.string()


def parse_joint_positions(data: bytes) -> tuple[int, str, dict]:
    """(stamp ns, frame_id, {joint name: position}) of a serialized sensor_msgs/JointState."""
    r = _Cdr(data)
    stamp, frame_id = r.header()
    names = [r.string() for _ in range(r.u32())]
    positions = r.f64s()
    if len(positions) != len(names):
        raise ValueError(f"{len(names)} names, {len(positions)} positions")
    return stamp, frame_id, dict(zip(names, positions))


def parse_point_stamped(data: bytes) -> tuple[int, str, float]:
    """(stamp ns, frame_id, point.x) of a serialized geometry_msgs/PointStamped."""
    r = _Cdr(data)
    stamp, frame_id = r.header()
    r.align(8)
    (x,) = struct.unpack_from("<d", data, r.pos)
    return stamp, frame_id, x
