"""A minimal Foxglove WebSocket client of the live view: subscribe by channel, count, decode.

Connects to ws://HOST:PORT (retrying until a connect timeout), offering the Foxglove SDK's
subprotocol ("foxglove.sdk.v1"; the older "foxglove.websocket.v1" too), reads the server's
serverInfo and advertise messages, subscribes to every advertised channel whose topic is
wanted (default: all), and reads binary messageData frames (opcode 0x01, uint32 subscription
id, uint64 log time [ns], payload; little endian) until the duration passes or the server
closes. Payloads of ros2msg/cdr channels are decoded with the schema the server advertised
(mcap_ros2), JSON channels with json. scripts/live_client.py is its command line; the tests
and the live benchmark (cartpole_sim/experiments/live_bench.py) run that.
"""
from __future__ import annotations

import json
import time
import zlib
from typing import Any, Callable, TextIO

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def values(schema_name: str, msg: Any) -> dict:
    """The fields a test compares of a decoded message (mcap_ros2), by its schema's type name."""
    name = schema_name.split("/")[-1]
    if name == "WrenchStamped":
        return {"force_x": msg.wrench.force.x}
    if name == "PointStamped":
        return {"x": msg.point.x}
    if name == "Image":
        return {"encoding": msg.encoding, "height": msg.height, "width": msg.width, "step": msg.step,
                "bytes": len(msg.data), "crc32": zlib.crc32(bytes(msg.data))}
    if name == "JointState":
        return {"name": list(msg.name), "position": list(msg.position), "effort": list(msg.effort)}
    if name == "CameraInfo":
        return {"height": msg.height, "width": msg.width, "k": list(msg.k)}
    if name == "DiagnosticArray":
        return {"status": [{"message": s.message, "values": {kv.key: kv.value for kv in s.values}}
                           for s in msg.status]}
    return {}


class Client:
    """One connection to a live view: subscribes by topic, counts and (with an out file) decodes
    what it receives. ``run`` returns the summary the script prints."""

    def __init__(self, host: str, port: int, topics: list[str] | None = None, decode: bool = True) -> None:
        self.url = f"ws://{host}:{port}"
        self.topics = set(topics) if topics else None
        self.decode = decode
        self.channels: dict[int, dict] = {}  # channel id -> advertised channel
        self.subscriptions: dict[int, dict] = {}  # subscription id -> channel
        self.decoders: dict[int, Callable[[bytes], Any] | None] = {}
        self.counts: dict[str, int] = {}
        self.nbytes: dict[str, int] = {}
        self.first_s = self.last_s = None
        self.server_info = None
        self.subprotocol = None

    def open(self, timeout_s: float) -> ClientConnection:
        """Connect, retrying every 0.1 s until timeout_s [s] passes (then the last error)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                ws = connect(self.url, subprotocols=SUBPROTOCOLS, max_size=None, open_timeout=5,
                             compression=None)
                self.subprotocol = ws.subprotocol
                return ws
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def on_text(self, ws: ClientConnection, text: str) -> None:
        """serverInfo is kept; each advertised channel of a wanted topic is subscribed to."""
        msg = json.loads(text)
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            subs = []
            for ch in msg["channels"]:
                self.channels[ch["id"]] = ch
                if self.topics is None or ch["topic"] in self.topics:
                    sid = len(self.subscriptions) + 1
                    self.subscriptions[sid] = ch
                    subs.append({"id": sid, "channelId": ch["id"]})
            if subs:
                ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def decoder(self, ch: dict) -> Callable[[bytes], Any] | None:
        """The payload decoder of a channel (ros2msg/cdr with its advertised schema, json), or None."""
        if ch["id"] not in self.decoders:
            if ch["encoding"] == "cdr" and ch.get("schemaEncoding") == "ros2msg":
                from mcap.records import Schema
                from mcap_ros2.decoder import DecoderFactory
                self.decoders[ch["id"]] = DecoderFactory().decoder_for(
                    "cdr", Schema(id=ch["id"], name=ch["schemaName"], encoding="ros2msg",
                                  data=ch["schema"].encode()))
            elif ch["encoding"] == "json":
                self.decoders[ch["id"]] = lambda data: json.loads(data)
            else:
                self.decoders[ch["id"]] = None
        return self.decoders[ch["id"]]

    def on_binary(self, data: bytes, out: TextIO | None) -> None:
        """Count a messageData frame; with `out`, write it as one decoded JSON line."""
        if data[0] != 0x01:  # messageData; the rest (time, ...) is not ours
            return
        sid = int.from_bytes(data[1:5], "little")
        log_time = int.from_bytes(data[5:13], "little")
        ch = self.subscriptions.get(sid)
        if ch is None:
            return
        topic = ch["topic"]
        now = time.monotonic()
        self.first_s = self.first_s or now
        self.last_s = now
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.nbytes[topic] = self.nbytes.get(topic, 0) + len(data) - 13
        if out is None:
            return
        record = {"topic": topic, "log_time_ns": log_time}
        dec = self.decoder(ch) if self.decode else None
        if dec is not None:
            msg = dec(data[13:])
            if ch["encoding"] == "json":
                record["json"] = msg
            else:
                header = getattr(msg, "header", None)
                if header is not None:
                    record["stamp_ns"] = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
                record.update(values(ch["schemaName"], msg))
        out.write(json.dumps(record) + "\n")

    def run(self, duration_s: float, connect_timeout_s: float, out: TextIO | None = None,
            slow: bool = False) -> dict:
        """Receive for duration_s [s] after connecting (or until the server closes); with `slow`,
        subscribe and never read again. The summary: url, subprotocol, ended, server,
        advertised topics, schemas, messages and bytes per topic, receiving_s [s]."""
        t_end = None
        closed = "duration"
        with self.open(connect_timeout_s) as ws:
            t_end = time.monotonic() + duration_s
            try:
                while time.monotonic() < t_end:
                    if slow and self.subscriptions:
                        time.sleep(min(1.0, max(0.0, t_end - time.monotonic())))
                        continue  # subscribed; never reads again
                    try:
                        data = ws.recv(timeout=max(0.01, min(0.5, t_end - time.monotonic())))
                    except TimeoutError:
                        continue
                    if isinstance(data, str):
                        self.on_text(ws, data)
                    else:
                        self.on_binary(data, out)
            except ConnectionClosed:
                closed = "server closed"
        return {"url": self.url, "subprotocol": self.subprotocol, "ended": closed,
                "server": (self.server_info or {}).get("name"),
                "advertised": sorted(ch["topic"] for ch in self.channels.values()),
                "schemas": {ch["topic"]: [ch["schemaName"], ch.get("schemaEncoding"), ch["encoding"]]
                            for ch in self.channels.values()},
                "messages": self.counts, "bytes": self.nbytes,
                "receiving_s": (self.last_s - self.first_s) if self.first_s else 0.0}


def receive(host: str, port: int, topics: list[str] | None = None, duration_s: float = 10.0,
            connect_timeout_s: float = 30.0, out_path: str | None = None, decode: bool = True,
            slow: bool = False) -> dict:
    """Client(host, port, topics).run(...), writing every message as a JSON line to out_path
    (line buffered) when given; raises OSError or TimeoutError when it cannot connect."""
    client = Client(host, port, topics, decode=decode)
    if out_path is None:
        return client.run(duration_s, connect_timeout_s, None, slow)
    with open(out_path, "w", buffering=1) as out:
        return client.run(duration_s, connect_timeout_s, out, slow)
