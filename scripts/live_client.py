#!/usr/bin/env python3
"""A minimal Foxglove WebSocket client of the live view: subscribe by channel, count, decode.

Connects to ws://HOST:PORT (retrying until --connect-timeout), offering the Foxglove SDK's
subprotocol ("foxglove.sdk.v1"; the older "foxglove.websocket.v1" too), reads the server's
serverInfo and advertise messages, subscribes to every advertised channel whose topic is in
--topics (default: all), and reads binary messageData frames (opcode 0x01, uint32 subscription
id, uint64 log time [ns], payload; little endian) until --duration passes or the server closes.
Payloads of ros2msg/cdr channels are decoded with the schema the server advertised (mcap_ros2),
JSON channels with json. The last stdout line is a JSON summary: subprotocol, channels
advertised, messages and bytes per topic, the first and last receive times.

--out FILE writes one JSON line per message: topic, log_time_ns, stamp_ns (header stamp, if
any) and the decoded values the tests compare (force.x, point.x, image size and CRC-32, joint
positions, JSON messages). --slow subscribes and then never reads (a client that falls behind).
The tests and the live benchmark use it; it is also a quick check of a running live view:

  python scripts/live_client.py --port 8765 --duration 5
  python scripts/live_client.py --topics /cartpole/camera/depth/image_raw --duration 60
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import zlib

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def values(schema_name: str, msg) -> dict:
    """The fields a test compares, by message type."""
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
    def __init__(self, host: str, port: int, topics=None, decode: bool = True) -> None:
        self.url = f"ws://{host}:{port}"
        self.topics = set(topics) if topics else None
        self.decode = decode
        self.channels: dict[int, dict] = {}  # channel id -> advertised channel
        self.subscriptions: dict[int, dict] = {}  # subscription id -> channel
        self.decoders: dict[int, object] = {}
        self.counts: dict[str, int] = {}
        self.nbytes: dict[str, int] = {}
        self.first_s = self.last_s = None
        self.server_info = None
        self.subprotocol = None

    def open(self, timeout_s: float):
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

    def on_text(self, ws, text: str) -> None:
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

    def decoder(self, ch: dict):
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

    def on_binary(self, data: bytes, out) -> None:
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

    def run(self, duration_s: float, connect_timeout_s: float, out=None, slow: bool = False) -> dict:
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8765)
    ap.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                    help="subscribe to these channels only (default: every advertised channel)")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds to receive after connecting")
    ap.add_argument("--connect-timeout", type=float, default=30.0,
                    help="keep retrying the connection this long (the server may not be up yet)")
    ap.add_argument("--out", default=None, metavar="FILE", help="write every message, decoded, as JSON lines")
    ap.add_argument("--no-decode", action="store_true", help="with --out: topic and log time only")
    ap.add_argument("--slow", action="store_true", help="subscribe, then never read (a client falling behind)")
    a = ap.parse_args(argv)
    if not 1 <= a.port <= 65535:
        ap.error(f"--port must be in [1, 65535], got {a.port}")
    if a.duration <= 0 or a.connect_timeout < 0:
        ap.error("--duration must be > 0 and --connect-timeout >= 0")
    client = Client(a.host, a.port, a.topics, decode=not a.no_decode)
    try:
        if a.out:
            with open(a.out, "w", buffering=1) as out:
                summary = client.run(a.duration, a.connect_timeout, out, a.slow)
        else:
            summary = client.run(a.duration, a.connect_timeout, None, a.slow)
    except (OSError, TimeoutError) as e:
        print(f"live_client: cannot connect to {client.url}: {e}", file=sys.stderr)
        return 1
    print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
