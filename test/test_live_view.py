"""The live view: Foxglove channels of the graph's messages, derived z, its faults, and a real
graph served to a Foxglove WebSocket client (scripts/live_client.py)."""
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import time
import zlib

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image, JointState

from cartpole_sim.live import cdr, layout
from cartpole_sim.runtime import ports
from cartpole_sim.live import view as lv
from cartpole_sim.runtime import protocol as proto
from cartpole_sim.bags import msgdefs
from cartpole_sim.bags.reader import BagReader
from cartpole_sim.runtime.graph import GraphSpec, node_commands, run_graph

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUN_GRAPH = os.path.join(ROOT, "scripts", "run_graph.py")
CLIENT = os.path.join(ROOT, "scripts", "live_client.py")


# ---- the plain class, without ROS processes ---------------------------------------------------
class FakeChannel:
    def __init__(self, topic, schema_name, schema_encoding, schema_data, message_encoding):
        self.topic, self.schema_name, self.schema_encoding = topic, schema_name, schema_encoding
        self.schema_data, self.message_encoding = schema_data, message_encoding
        self.sinks = True
        self.logged = []

    def log(self, msg, *, log_time=None):
        assert isinstance(msg, bytes)
        self.logged.append((msg, log_time))

    def has_sinks(self):
        return self.sinks


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def make_view(**kw):
    channels = {}

    def factory(topic, *args):
        channels[topic] = FakeChannel(topic, *args)
        return channels[topic]

    clock = Clock()
    kw.setdefault("fixation_m", 0.8)
    view = lv.LiveView(factory, time_ns=lambda: int(clock.t * 1e9), monotonic=clock, **kw)
    return view, channels, clock


def joint_states(stamp_ns, h, theta):
    m = JointState()
    proto.to_stamp(m.header.stamp, stamp_ns)
    m.name = [proto.CART_JOINT_NAME, proto.POLE_JOINT_NAME]
    m.position, m.velocity, m.effort = [h, theta], [0.0, 0.0], [1.5, 0.0]
    return serialize_message(m)


def fixation(stamp_ns, z):
    m = PointStamped()
    proto.to_stamp(m.header.stamp, stamp_ns)
    m.point.x = z
    return serialize_message(m)


def point_x(data):
    m = deserialize_message(data, PointStamped)
    return proto.stamp_ns(m.header.stamp), m.point.x


@pytest.mark.parametrize("frame_id", ["", "a", "abc", "abcd", "camera_optical_frame", "x" * 9])
def test_point_stamped_encoding_is_what_rclpy_serializes(frame_id):
    m = PointStamped()
    proto.to_stamp(m.header.stamp, 12_345_678_901)
    m.header.frame_id = frame_id
    m.point.x, m.point.y, m.point.z = 0.123, -4.5, 1e-9
    ours = cdr.encode_point_stamped(12_345_678_901, frame_id, 0.123, -4.5, 1e-9)
    theirs = serialize_message(m)
    assert len(ours) == len(theirs)  # the same layout; rclpy leaves its padding bytes unset
    assert deserialize_message(ours, PointStamped) == m
    pad = -(12 + len(frame_id) + 1) % 8
    body = 4 + 12 + len(frame_id) + 1
    assert ours[:body] == theirs[:body] and ours[body + pad:] == theirs[body + pad:]


@pytest.mark.parametrize("frame_id", ["", "a", "abcd", "camera_optical_frame"])
@pytest.mark.parametrize("names", [[], ["cart_slider", "pole_hinge"], ["pole_hinge", "x", "cart_slider"]])
def test_the_per_frame_parsers_read_what_rclpy_serialized(frame_id, names):
    m = JointState()
    proto.to_stamp(m.header.stamp, 7_000_000_123)
    m.header.frame_id = frame_id
    m.name = names
    m.position = [0.1 * (i + 1) for i in range(len(names))]
    m.velocity, m.effort = [1.0] * len(names), [2.0] * len(names)
    assert cdr.parse_joint_positions(serialize_message(m)) == (7_000_000_123, frame_id,
                                                              dict(zip(names, m.position)))
    p = PointStamped()
    proto.to_stamp(p.header.stamp, 7_000_000_123)
    p.header.frame_id = frame_id
    p.point.x = -0.0421
    assert cdr.parse_point_stamped(serialize_message(p)) == (7_000_000_123, frame_id, -0.0421)
    for bad in (b"", b"\x00\x01\x00\x00", serialize_message(m)[:13]):
        with pytest.raises((ValueError, struct.error)):
            cdr.parse_joint_positions(bad)


def test_every_topic_is_served_raw_with_its_ros2msg_schema_and_cdr():
    view, ch, _ = make_view(topics=list(proto.TOPIC_TYPES))
    for topic, type_name in proto.TOPIC_TYPES.items():
        c = ch[topic]
        assert (c.schema_name, c.schema_encoding, c.message_encoding) == (type_name, "ros2msg", "cdr")
        assert c.schema_data == msgdefs.ros2msg_schema(type_name).encode()  # what the bags embed
    for name in (proto.LIVE_Z_TRUE_CHANNEL, proto.LIVE_Z_ERROR_CHANNEL):
        assert (ch[name].schema_name, ch[name].message_encoding) == ("geometry_msgs/msg/PointStamped", "cdr")
    assert (ch[proto.LIVE_EVENTS_CHANNEL].schema_name, ch[proto.LIVE_EVENTS_CHANNEL].message_encoding) == (
        "foxglove.Log", "json")
    w = WrenchStamped()
    w.wrench.force.x = -3.25
    data = serialize_message(w)
    view.on_message(proto.FORCE_TOPIC, data)
    assert ch[proto.FORCE_TOPIC].logged == [(data, 100_000_000_000)]  # unchanged, receive time
    view.on_message("/not/ours", b"x")  # ignored
    assert view.stats()["forwarded"][proto.FORCE_TOPIC] == 1
    assert proto.CLOCK_TOPIC not in lv.DEFAULT_TOPICS and proto.EPISODE_ACK_TOPIC not in lv.DEFAULT_TOPICS


def test_true_z_and_the_perception_error_are_derived_by_frame_stamp():
    view, ch, _ = make_view(fixation_m=0.8)
    view.on_message(proto.JOINT_STATES_TOPIC, joint_states(20_000_000, 0.1, 0.05))
    z = 0.1 + 0.8 * math.sin(0.05)
    assert point_x(ch[proto.LIVE_Z_TRUE_CHANNEL].logged[0][0]) == (20_000_000, pytest.approx(z, abs=1e-15))
    view.on_message(proto.FIXATION_TOPIC, fixation(20_000_000, z + 0.002))
    stamp, err = point_x(ch[proto.LIVE_Z_ERROR_CHANNEL].logged[0][0])
    assert stamp == 20_000_000 and err == pytest.approx(0.002, abs=1e-12)
    # a fixation that arrives before its frame's joint state is matched when it comes
    view.on_message(proto.FIXATION_TOPIC, fixation(40_000_000, -0.01))
    view.on_message(proto.JOINT_STATES_TOPIC, joint_states(40_000_000, -0.02, 0.0))
    assert point_x(ch[proto.LIVE_Z_ERROR_CHANNEL].logged[1][0]) == (40_000_000, pytest.approx(0.01))
    # a fixation of no known frame gives no error; a NaN estimate neither
    view.on_message(proto.FIXATION_TOPIC, fixation(60_000_000, math.nan))
    assert view.stats()["derived"] == {"z_true": 2, "z_error": 2, "events": 0}


def test_images_are_forwarded_at_most_at_the_image_rate_and_the_rest_counted():
    view, ch, clock = make_view(image_rate_hz=30.0)
    img = serialize_message(Image(height=2, width=2, encoding="32FC1", step=8, data=bytes(16)))
    for _ in range(100):  # 1 kHz for 0.1 s
        view.on_message(proto.DEPTH_TOPIC, img)
        view.on_message(proto.JOINT_STATES_TOPIC, joint_states(0, 0.0, 0.0))
        clock.t += 0.001
    s = view.stats()
    assert s["forwarded"][proto.DEPTH_TOPIC] == 3  # t = 0, 1/30, 2/30 (+ rounding: 0, 34, 68 ms)
    assert s["throttled"][proto.DEPTH_TOPIC] == 97 and s["received"][proto.DEPTH_TOPIC] == 100
    assert s["forwarded"][proto.JOINT_STATES_TOPIC] == 100  # scalars: every message
    every, ch2, _ = make_view(image_rate_hz=0.0)
    for _ in range(10):
        every.on_message(proto.DEPTH_TOPIC, img)
    assert every.stats()["forwarded"][proto.DEPTH_TOPIC] == 10 and every.stats()["image_rate_hz"] == 0.0


def test_nothing_is_logged_or_decoded_for_a_channel_nobody_subscribes_to():
    view, ch, _ = make_view()
    for c in ch.values():
        c.sinks = False
    view.on_message(proto.JOINT_STATES_TOPIC, joint_states(0, 0.0, 0.0))
    view.on_message(proto.EPISODE_TOPIC, serialize_message(proto.episode_event(proto.START, 1, 0)))
    assert all(not c.logged for c in ch.values())
    s = view.stats()
    assert s["received"][proto.JOINT_STATES_TOPIC] == 1 and s["forwarded"][proto.JOINT_STATES_TOPIC] == 0
    assert s["derived"] == {"z_true": 0, "z_error": 0, "events": 0}


def test_malformed_messages_are_forwarded_unchanged_and_counted():
    view, ch, _ = make_view()
    bad_names = JointState()
    bad_names.name, bad_names.position = ["a", "b"], [0.0, 0.0]
    for topic, data in ((proto.JOINT_STATES_TOPIC, b"\x00\x01\x00\x00garbage"),
                        (proto.JOINT_STATES_TOPIC, serialize_message(bad_names)),
                        (proto.FIXATION_TOPIC, b""), (proto.EPISODE_TOPIC, b"\x00\x01")):
        view.on_message(topic, data)
    s = view.stats()
    assert s["undecodable"][proto.JOINT_STATES_TOPIC] == 2 and s["undecodable"][proto.FIXATION_TOPIC] == 1
    assert s["undecodable"][proto.EPISODE_TOPIC] == 1
    assert s["forwarded"][proto.JOINT_STATES_TOPIC] == 2  # mirrored as the graph sent them
    assert not ch[proto.LIVE_Z_TRUE_CHANNEL].logged


def test_episode_events_become_readable_log_lines_once_each():
    view, ch, _ = make_view()
    start = serialize_message(proto.episode_event(proto.START, 3, 20_000_000_000))
    for _ in range(3):  # the sim repeats an unacknowledged start
        view.on_message(proto.EPISODE_TOPIC, start)
    view.on_message(proto.EPISODE_TOPIC, serialize_message(
        proto.episode_event(proto.END, 3, 22_000_000_000, reason="theta_limit", steps=100)))
    view.on_message(proto.EPISODE_TOPIC, serialize_message(
        proto.episode_event(proto.ACK, 3, 20_000_000_000, node="c", role="controller")))
    lines = [json.loads(m) for m, _ in ch[proto.LIVE_EVENTS_CHANNEL].logged]
    assert [(x["message"], x["level"]) for x in lines] == [
        ("episode 3 start (sim t = 20.00 s)", lv.LOG_INFO),
        ("episode 3 end: theta_limit after 100 steps (reward 100; sim t = 22.00 s)", lv.LOG_WARNING)]
    assert set(lines[0]) == {"timestamp", "level", "message", "name", "file", "line"}  # foxglove.Log
    assert len(ch[proto.EPISODE_TOPIC].logged) == 5  # the raw events: all of them


def test_clients_are_tracked_by_their_subscriptions():
    view, ch, _ = make_view()
    view.on_subscribe(1, 10)
    view.on_subscribe(1, 11)
    view.on_subscribe(2, 10)
    view.on_unsubscribe(1, 10)
    assert view.stats()["clients_now"] == 2
    view.on_unsubscribe(1, 11)
    view.on_unsubscribe(2, 10)
    s = view.stats()
    assert (s["clients_now"], s["clients_seen"], s["clients_peak"]) == (0, 2, 2)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="fixation"):
        make_view(fixation_m=1.5)
    with pytest.raises(ValueError, match="image_rate_hz"):
        make_view(image_rate_hz=-1.0)
    with pytest.raises(ValueError, match="unknown topics"):
        make_view(topics=["/nope"])


def test_lost_frames_are_counted_from_gaps_in_the_frame_stamps():
    view, ch, _ = make_view()
    w = WrenchStamped()
    for k in (0, 1, 2, 5, 6, 6, 4, 10):  # 3, 4 lost; a duplicate and a late one are no gap; 7-9 lost
        proto.to_stamp(w.header.stamp, k * lv.FRAME_NS)
        view.on_message(proto.FORCE_TOPIC, serialize_message(w))
    assert view.stats()["missed"][proto.FORCE_TOPIC] == 5
    view.reading(proto.FORCE_TOPIC, False)  # not read meanwhile: no gap
    proto.to_stamp(w.header.stamp, 100 * lv.FRAME_NS)
    view.on_message(proto.FORCE_TOPIC, serialize_message(w))
    assert view.stats()["missed"][proto.FORCE_TOPIC] == 5
    data = serialize_message(w)
    assert cdr.cdr_header_stamp(data) == 100 * lv.FRAME_NS
    assert cdr.cdr_header_stamp(b"\x00\x01") is None and cdr.cdr_header_stamp(b"\x00\x00" + data[2:]) is None


def test_the_view_reads_only_the_topics_some_client_needs():
    view, ch, _ = make_view()
    for c in ch.values():
        c.sinks = False
    assert view.needed_topics() == set()
    ch[proto.DEPTH_TOPIC].sinks = True
    assert view.needed_topics() == {proto.DEPTH_TOPIC}
    ch[proto.LIVE_Z_TRUE_CHANNEL].sinks = True
    assert view.needed_topics() == {proto.DEPTH_TOPIC, proto.JOINT_STATES_TOPIC}
    ch[proto.LIVE_Z_ERROR_CHANNEL].sinks = True
    ch[proto.EPISODE_TOPIC].sinks = True  # read from the start anyway
    assert view.needed_topics() == {proto.DEPTH_TOPIC, proto.JOINT_STATES_TOPIC, proto.FIXATION_TOPIC}
    only, ch2, _ = make_view(topics=[proto.FORCE_TOPIC])
    assert only.needed_topics() == {proto.FORCE_TOPIC}  # never a topic it does not serve


# ---- the layout ----------------------------------------------------------------------------
def test_the_shipped_layout_is_the_built_one_and_names_what_is_served():
    with open(layout.LAYOUT_PATH) as f:
        text = f.read()
    assert text == layout.build_layout(), "regenerate: python -m cartpole_sim.live.layout --write-layout"
    shipped = json.loads(text)
    panels = []

    def walk(node):
        if node.get("type") == "panel":
            panels.append(node)
        for item in node.get("items", []):
            walk(item["content"])
    walk(shipped["content"])
    titles = {p["panelType"]: p.get("title") for p in panels}
    assert sorted(p["panelType"] for p in panels) == sorted(
        ["Image", "Log", "Plot", "Plot", "RawMessages", "VariableSlider"]), titles
    served = set(proto.TOPIC_TYPES) | {proto.LIVE_Z_TRUE_CHANNEL, proto.LIVE_Z_ERROR_CHANNEL,
                                       proto.LIVE_EVENTS_CHANNEL, layout.SCRIPT_Z_TRUE, layout.SCRIPT_Z_ERROR}
    paths = [s["value"] for p in panels if p["panelType"] == "Plot" for s in p["config"]["paths"]]
    assert f"{proto.FIXATION_TOPIC}.point.x" in paths and f"{proto.LIVE_Z_TRUE_CHANNEL}.point.x" in paths
    assert f"{proto.FORCE_TOPIC}.wrench.force.x" in paths
    for path in paths:
        assert path.split(".")[0] in served, path
    image = next(p for p in panels if p["panelType"] == "Image")
    assert image["config"]["imageMode"]["imageTopic"] == proto.DEPTH_TOPIC
    assert "calibrationTopic" not in image["config"]["imageMode"]  # camera info: not read per frame
    scripts = shipped["userScripts"]
    for script, out in ((scripts["z_true"], layout.SCRIPT_Z_TRUE), (scripts["z_error"], layout.SCRIPT_Z_ERROR)):
        assert f'export const output = "{out}";' in script["sourceCode"]
        assert proto.JOINT_STATES_TOPIC in script["sourceCode"]
    assert shipped["variables"] == {"l0": 1.0}


def test_setup_ships_the_layout_and_the_live_view_executable():
    with open(os.path.join(ROOT, "setup.py")) as f:
        setup = f.read()
    assert '"foxglove_layout.json"' in setup and "live_view = cartpole_sim.live.view_node:main" in setup
    with open(os.path.join(ROOT, "requirements.txt")) as f:
        reqs = f.read().split()
    assert "foxglove-sdk==0.30.3" in reqs and any(r.startswith("websockets==") for r in reqs)


# ---- the node and the launcher --------------------------------------------------------------
def test_with_live_nothing_waits_for_the_live_view_and_it_is_no_recorder(tmp_path):
    base = node_commands(GraphSpec(controller="hinf", sensor="depth"), str(tmp_path))
    live = node_commands(GraphSpec(controller="hinf", sensor="depth", live=True, live_port=9999), str(tmp_path))

    def params(argv):
        return {a.split(":=")[0]: a.split(":=", 1)[1] for a in argv if ":=" in a}
    assert "live_view" not in base
    p = params(live["live_view"])
    assert p["port"] == "9999" and p["fixation"] == "1.0" and p["image_rate_hz"] == "30.0"
    assert p["topics"] == ("['/cartpole/joint_states','/cartpole/episode','/cartpole/force',"
                           "'/cartpole/camera/camera_info','/cartpole/camera/depth/image_raw','/cartpole/fixation']")
    # the sim's start-up counts and perception's readers are those of the graph without it
    assert live["sim"] == base["sim"] and live["perception"] == base["perception"]
    assert "recorders" not in params(live["sim"])  # no acks, no flow control
    assert list(live)[0] == "live_view"  # started before the sim


@pytest.fixture
def busy_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    yield s.getsockname()[1]
    s.close()


def test_a_port_in_use_fails_at_start_with_a_clear_message(busy_port, spare_domain_id, tmp_path):
    with pytest.raises(ports.PortInUse, match=f"port {busy_port} is in use"):
        ports.check_port_free(busy_port)
    ports.check_port_free(0)
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, RUN_GRAPH, "--live", "--live-port", str(busy_port), "--episodes", "1",
                        "--domain-id", str(spare_domain_id)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and f"port {busy_port} is in use" in p.stderr and "--live-port" in p.stderr
    assert time.monotonic() - t0 < 20 and not p.stdout  # no node was started
    env = {**os.environ, "ROS_DOMAIN_ID": str(spare_domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    p = subprocess.run([sys.executable, "-m", "cartpole_sim.live.view_node", "--ros-args", "-p",
                        f"port:={busy_port}"], capture_output=True, text=True, timeout=60, cwd=ROOT, env=env)
    assert p.returncode == 2 and f"port {busy_port} is in use" in p.stderr
    # and run_graph() (the sweeps' way in) raises before starting anything
    from cartpole_sim.runtime.graph import GraphError
    with pytest.raises(GraphError, match="in use"):
        run_graph(GraphSpec(live=True, live_port=busy_port, domain_id=spare_domain_id), timeout_s=30)


def test_run_graph_refuses_live_options_without_live():
    p = subprocess.run([sys.executable, RUN_GRAPH, "--live-port", "9000"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2 and "--live" in p.stderr
    p = subprocess.run([sys.executable, RUN_GRAPH, "--live", "--live-port", "70000"], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and "--live-port" in p.stderr
    for script in (RUN_GRAPH, CLIENT):
        h = subprocess.run([sys.executable, script, "--help"], capture_output=True, text=True, timeout=60)
        assert h.returncode == 0 and ("--live" in h.stdout or "--topics" in h.stdout)


# ---- a real graph and real clients ------------------------------------------------------------
def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_client(port, out=None, *extra):
    argv = [sys.executable, CLIENT, "--port", str(port), "--duration", "120", "--connect-timeout", "60"]
    if out is not None:
        argv += ["--out", str(out)]
    return subprocess.Popen(argv + list(extra), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(client, timeout=30):
    out, err = client.communicate(timeout=timeout)
    assert client.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def test_a_foxglove_client_receives_what_the_graph_published(domain_id, tmp_path):
    port = free_port()
    client = start_client(port, tmp_path / "live.jsonl")
    try:
        spec = GraphSpec(controller="hinf", sensor="depth", episodes=2, domain_id=domain_id, live=True,
                         live_port=port, bag=str(tmp_path / "bag"))
        result = run_graph(spec, timeout_s=150)
    finally:
        if client.poll() is None:
            time.sleep(1.0)
    summary = finish(client)  # it ends when the server closes
    assert result["episodes"] == 2 and result["lockstep_timeouts"] == 0
    assert summary["subprotocol"] == "foxglove.sdk.v1" and summary["ended"] == "server closed"
    assert summary["schemas"][proto.DEPTH_TOPIC] == ["sensor_msgs/msg/Image", "ros2msg", "cdr"]
    assert summary["schemas"][proto.FORCE_TOPIC] == ["geometry_msgs/msg/WrenchStamped", "ros2msg", "cdr"]
    live = result["live_stats"]
    # best effort: DDS may drop what the view takes too late (counted), never the loop's messages
    assert live["missed"][proto.JOINT_STATES_TOPIC] < 0.2 * result["steps"], live
    assert live["connections"] >= 1

    bag = BagReader(str(tmp_path / "bag"))
    published = {}
    for topic in (proto.FORCE_TOPIC, proto.FIXATION_TOPIC, proto.JOINT_STATES_TOPIC, proto.DEPTH_TOPIC):
        published[topic] = {proto.stamp_ns(m.header.stamp): m for m in
                            (msg for _, msg in _decoded(bag, topic))}
    received = {}
    with open(tmp_path / "live.jsonl") as f:
        for line in f:
            r = json.loads(line)
            received.setdefault(r["topic"], []).append(r)
    # every force and fixation the client decoded is the value the graph published for that frame
    for topic, key, field in ((proto.FORCE_TOPIC, "force_x", lambda m: m.wrench.force.x),
                              (proto.FIXATION_TOPIC, "x", lambda m: m.point.x)):
        got = received[topic]
        assert len(got) >= 0.5 * len(published[topic]), (topic, len(got), len(published[topic]))
        for r in got:
            assert r[key] == field(published[topic][r["stamp_ns"]]), (topic, r)
    # true z and the perception error, from the same frames
    for r in received[proto.LIVE_Z_TRUE_CHANNEL]:
        s = proto.state_from_joint_states(published[proto.JOINT_STATES_TOPIC][r["stamp_ns"]])
        assert r["x"] == pytest.approx(s[0] + math.sin(s[2]), abs=1e-12)
    errors = [r for r in received[proto.LIVE_Z_ERROR_CHANNEL]]
    assert len(errors) >= 0.5 * len(received[proto.FIXATION_TOPIC])
    for r in errors:
        s = proto.state_from_joint_states(published[proto.JOINT_STATES_TOPIC][r["stamp_ns"]])
        z_hat = published[proto.FIXATION_TOPIC][r["stamp_ns"]].point.x
        assert r["x"] == pytest.approx(z_hat - (s[0] + math.sin(s[2])), abs=1e-12)
    assert np.abs([r["x"] for r in errors]).max() < 0.01  # the depth CNN errs by < 1 cm
    # the image channel carries frames: the graph's own, at most ~30 a second
    frames = received[proto.DEPTH_TOPIC]
    assert len(frames) >= 2 and live["throttled"][proto.DEPTH_TOPIC] > 0
    for r in frames:
        m = published[proto.DEPTH_TOPIC][r["stamp_ns"]]
        assert (r["encoding"], r["height"], r["width"], r["bytes"]) == ("32FC1", 120, 100, 48000)
        assert r["crc32"] == zlib.crc32(bytes(m.data))
    events = [r["json"]["message"] for r in received[proto.LIVE_EVENTS_CHANNEL]]
    assert events[-1].startswith("episode 2 end: ") and all(e.startswith("episode ") for e in events)


def test_without_clients_the_live_view_reads_only_the_episode_events(domain_id):
    r = run_graph(GraphSpec(controller="lqr", sensor="depth", episodes=1, domain_id=domain_id, live=True,
                            live_port=free_port()), timeout_s=120)
    live = r["live_stats"]
    assert r["mean_reward"] == 500.0 and live["connections"] == 0
    assert live["received"][proto.EPISODE_TOPIC] >= 1  # best effort: a start before it matched is not seen
    assert sum(n for t, n in live["received"].items() if t != proto.EPISODE_TOPIC) == 0


def _decoded(bag, topic):
    for raw in bag.raw_messages([topic]):
        yield raw, bag.decode(raw)


def test_clients_that_die_lag_or_crowd_never_stop_the_graph(domain_id, tmp_path):
    port = free_port()
    killed_out = tmp_path / "killed.jsonl"
    killed = start_client(port, killed_out, "--no-decode")
    slow = start_client(port, None, "--slow")  # subscribes to everything, never reads
    crowd = [start_client(port, None, "--duration", "1.5") for _ in range(3)]  # come and go
    state = {"killed_at_lines": None}

    def monitor(pids):
        if state["killed_at_lines"] is None and killed_out.exists():
            with open(killed_out) as f:
                n = sum(1 for _ in f)
            if n >= 200:  # mid-run: it has been receiving
                killed.send_signal(signal.SIGKILL)
                state["killed_at_lines"] = n

    spec = GraphSpec(controller="hinf", sensor="true", images="depth", episodes=3, domain_id=domain_id,
                     live=True, live_port=port, live_image_rate_hz=0.0)  # every image to every client
    try:
        result = run_graph(spec, timeout_s=150, monitor=monitor)
    finally:
        for p in [killed, slow] + crowd:
            if p.poll() is None:
                p.kill()
            p.communicate()
    assert state["killed_at_lines"] is not None, "the client was not killed mid-run"
    assert killed.returncode == -signal.SIGKILL
    assert result["episodes"] == 3 and result["mean_reward"] == 500.0  # the run completed, result intact
    assert result["lockstep_timeouts"] == 0 and result["stale_forces"] == 0
    live = result["live_stats"]
    assert live["connections"] >= 5 and live["clients_peak"] >= 2
    assert live["missed"][proto.JOINT_STATES_TOPIC] < 0.05 * result["steps"]
