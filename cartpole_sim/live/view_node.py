"""Live view node: serves the running graph over the Foxglove WebSocket protocol on localhost.

Subscribes to the graph's topics as serialized messages (as the recorder does, but best effort,
keep_last 50: ``protocol.LIVE_QOS``) and hands them to ``live_view.LiveView``, which logs them
on Foxglove channels (ros2msg schemas, cdr) of a server the Foxglove SDK runs in this process,
and derives the true z, the perception error, readable episode events and its own counters
(see cartpole_sim/live/view.py for the channels and the drop policy). It takes no part in the
reset protocol and publishes nothing on ROS: the sim never waits for it, and a slow, absent or
disconnected client costs nothing but that client's dropped messages.

It reads /cartpole/episode from the start and every other topic only once the graph runs: after
the first episode event or the first reset ack on /cartpole/episode_ack (the sim publishes a
start only once every node it waits for is matched, so this reader never stands in for one of
them; the acks, read until then, cover a first start published before this reader matched), and
only while a client subscribes to a channel that needs the topic (checked every
``reconcile_s``, 0.2 s): with no client connected it costs the graph nothing but the episode
events.

Parameters: ``port`` (8765; 0 = any free port, logged), ``host`` (127.0.0.1), ``fixation`` (l0
[m], for the true z), ``topics`` (default: every graph topic but /clock and the acks),
``image_rate_hz`` (30; 0 = every frame), ``backlog`` (messages queued per client before the
oldest is dropped, 1024), ``reconcile_s`` (0.2), ``stats_path`` (the counters as JSON, written
at exit). A port in use makes it exit with code 2 and a one-line message at start.

Run alone beside a running graph (same ROS_DOMAIN_ID; it starts reading at the next episode
event, and FASTRTPS_DEFAULT_PROFILES_FILE=cartpole_sim/runtime/fastdds.xml as run_graph sets it):
  python -m cartpole_sim.live.view_node --ros-args -p port:=8765 -p fixation:=1.0
"""
from __future__ import annotations

import json
import logging
import sys

import foxglove
from foxglove import Schema
from rclpy.node import Node

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.live.view import DEFAULT_IMAGE_RATE_HZ, DEFAULT_PORT, DEFAULT_TOPICS, LiveView
from cartpole_sim.runtime.ports import DEFAULT_HOST, PortInUse, check_port_free, port_in_use_message
from cartpole_sim.bags.recorder_node import _message_class
from cartpole_sim.runtime.process import run_node


class _SdkLogCounter(logging.Handler):
    """Counts the Foxglove SDK's log lines about clients: connections and full outboxes (a
    slow client's dropped messages; the SDK logs that at most every 30 s)."""

    def __init__(self, view: LiveView, logger) -> None:
        super().__init__(logging.INFO)
        self.view, self.logger = view, logger
        self.connections = 0

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        if "outbox for client" in text:
            self.view.slow_client_warnings += 1
            self.logger.warning(f"a client is not keeping up; the SDK drops its oldest messages ({text})",
                                throttle_duration_sec=5.0)
        elif text.startswith("Registered client"):
            self.connections += 1
            self.logger.info(text)
        elif text.startswith("Unregistered client") or record.levelno >= logging.WARNING:
            self.logger.info(text)


class _Listener:
    """foxglove.websocket.ServerListener: who subscribes to what."""

    def __init__(self, view: LiveView) -> None:
        self.view = view

    def on_subscribe(self, client, channel) -> None:
        self.view.on_subscribe(client.id, channel.id)

    def on_unsubscribe(self, client, channel) -> None:
        self.view.on_unsubscribe(client.id, channel.id)


class LiveViewNode(Node):
    def __init__(self) -> None:
        super().__init__("cartpole_live_view")
        self.declare_parameter("port", DEFAULT_PORT)
        self.declare_parameter("host", DEFAULT_HOST)
        self.declare_parameter("fixation", 1.0)
        self.declare_parameter("topics", list(DEFAULT_TOPICS))
        self.declare_parameter("image_rate_hz", DEFAULT_IMAGE_RATE_HZ)
        self.declare_parameter("backlog", 1024)
        self.declare_parameter("reconcile_s", 0.2)
        self.declare_parameter("stats_path", "")
        self.declare_parameter("run_id", "")  # run_graph sets it: other runs' messages are dropped
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        port, host, backlog = int(g("port")), str(g("host")), int(g("backlog"))
        if backlog < 1:
            raise ValueError(f"parameter backlog must be >= 1, got {backlog}")
        check_port_free(port, host)  # PortInUse (a ValueError): exit 2 with its message

        def make_channel(topic, schema_name, schema_encoding, schema_data, message_encoding):
            return foxglove.Channel(topic, schema=Schema(name=schema_name, encoding=schema_encoding,
                                                         data=schema_data),
                                    message_encoding=message_encoding)

        self.view = LiveView(make_channel, float(g("fixation")), list(g("topics")), float(g("image_rate_hz")),
                             run_id=str(g("run_id")))
        self.sdk_log = _SdkLogCounter(self.view, self.get_logger())
        sdk_logger = logging.getLogger("foxglove")
        sdk_logger.addHandler(self.sdk_log)
        sdk_logger.setLevel(logging.INFO)
        sdk_logger.propagate = False
        foxglove.set_log_level("INFO")
        try:
            self.server = foxglove.start_server(name="visual_cartpole live view", host=host, port=port,
                                                server_listener=_Listener(self.view),
                                                message_backlog_size=backlog)
        except RuntimeError as e:  # lost a race for the port since the check
            raise PortInUse(port_in_use_message(port, host, e)) from None
        self.port = self.server.port
        self.graph_running = False  # an episode event or reset ack seen: the sim has started
        self.subs: dict[str, object] = {}  # topic -> subscription, while a client needs it
        on_message = self.view.on_message  # ignores /cartpole/episode if not among its topics

        def episode_callback(data: bytes, *info) -> None:
            if not self.view.of_this_run(proto.EPISODE_TOPIC, data):
                return
            if not self.graph_running:
                self.graph_running = True
                self.reconcile()
            on_message(proto.EPISODE_TOPIC, data)
        self.create_subscription(_message_class(proto.TOPIC_TYPES[proto.EPISODE_TOPIC]), proto.EPISODE_TOPIC,
                                 episode_callback, proto.LIVE_QOS, raw=True)

        def ack_callback(data: bytes, *info) -> None:  # a controller's reset ack: the sim has started
            if self.graph_running or not self.view.of_this_run(proto.EPISODE_ACK_TOPIC, data):
                return
            try:
                event = proto.parse_episode_event(self.view.decode(proto.EPISODE_ACK_TOPIC, data))
            except Exception:
                return
            if event is not None and event["kind"] == proto.ACK:  # not a recorder's progress
                self.graph_running = True  # the timer's reconcile reads the topics and drops this one
        self.ack_sub = self.create_subscription(_message_class(proto.TOPIC_TYPES[proto.EPISODE_ACK_TOPIC]),
                                                proto.EPISODE_ACK_TOPIC, ack_callback, proto.LIVE_QOS, raw=True)
        reconcile_s = float(g("reconcile_s"))
        if not reconcile_s > 0:
            raise ValueError(f"parameter reconcile_s must be > 0, got {reconcile_s}")
        self.create_timer(reconcile_s, lambda: self.reconcile(drop_ack_reader=True))
        self.create_timer(1.0, self.view.publish_stats)
        self.get_logger().info(f"serving {len(self.view.topics)} topics on ws://{host}:{self.port} "
                               f"(Foxglove: Open connection > Foxglove WebSocket); images at most "
                               f"{self.view.stats()['image_rate_hz']:g} Hz")

    def _callback(self, topic: str):
        on_message = self.view.on_message

        def callback(data: bytes, *info) -> None:  # EventsExecutor: data only
            on_message(topic, data)
        return callback

    def reconcile(self, drop_ack_reader: bool = False) -> None:
        """Read exactly the topics some client needs (in the executor's thread: the server's
        callbacks come from its own threads)."""
        if not self.graph_running:
            return
        if drop_ack_reader and self.ack_sub is not None:  # only the first ack was needed
            self.destroy_subscription(self.ack_sub)
            self.ack_sub = None
        need = self.view.needed_topics()
        for topic in sorted(need - set(self.subs)):
            cls = _message_class(proto.TOPIC_TYPES[topic])
            self.view.reading(topic, True)
            self.subs[topic] = self.create_subscription(cls, topic, self._callback(topic), proto.LIVE_QOS,
                                                        raw=True)
        for topic in sorted(set(self.subs) - need):
            self.destroy_subscription(self.subs.pop(topic))
            self.view.reading(topic, False)

    def on_exit(self) -> None:
        stats = {**self.view.stats(), "port": self.port, "connections": self.sdk_log.connections}
        path = self.get_parameter("stats_path").value
        if path:
            with open(path, "w") as f:
                json.dump(stats, f)
        self.server.stop()
        print(f"cartpole_live_view: stopped; received {sum(stats['received'].values())} messages, "
              f"forwarded {sum(stats['forwarded'].values())}, throttled {sum(stats['throttled'].values())}; "
              f"{stats['connections']} connection(s), {stats['slow_client_warnings']} slow-client warning(s)",
              file=sys.stderr)


def main(args=None) -> int:
    return run_node("cartpole_live_view", LiveViewNode, args)


if __name__ == "__main__":
    sys.exit(main())
