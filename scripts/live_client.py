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
The client is cartpole_sim/live/client.py. The tests and the live benchmark use this script;
it is also a quick check of a running live view:

  python scripts/live_client.py --port 8765 --duration 5
  python scripts/live_client.py --topics /cartpole/camera/depth/image_raw --duration 60
"""
from __future__ import annotations

import argparse
import json
import sys


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--host", default="127.0.0.1", help="the live view's host (default: 127.0.0.1)")
    ap.add_argument("--port", type=int, default=8765, help="its WebSocket port, 1-65535 (default: 8765)")
    ap.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                    help="subscribe to these channels only (default: every advertised channel)")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds to receive after connecting")
    ap.add_argument("--connect-timeout", type=float, default=30.0,
                    help="keep retrying the connection this long (the server may not be up yet)")
    ap.add_argument("--out", default=None, metavar="FILE", help="write every message, decoded, as JSON lines")
    ap.add_argument("--no-decode", action="store_true", help="with --out: topic and log time only")
    ap.add_argument("--slow", action="store_true", help="subscribe, then never read (a client falling behind)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if not 1 <= a.port <= 65535:
        ap.error(f"--port must be in [1, 65535], got {a.port}")
    if a.duration <= 0 or a.connect_timeout < 0:
        ap.error("--duration must be > 0 and --connect-timeout >= 0")
    from cartpole_sim.live.client import receive

    try:
        summary = receive(a.host, a.port, a.topics, a.duration, a.connect_timeout, a.out,
                          decode=not a.no_decode, slow=a.slow)
    except (OSError, TimeoutError) as e:
        print(f"live_client: cannot connect to ws://{a.host}:{a.port}: {e}", file=sys.stderr)
        return 1
    print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
