"""Bags: written by the recorder, read back by rosbags (an independent reader), kill-safe."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from cartpole_sim.runtime import protocol as proto
from cartpole_sim.bags.msgdefs import ros2msg_schema, type_hash
from cartpole_sim.bags.reader import BagReader, repair
from cartpole_sim.runtime.graph import GraphSpec, graph_env, run_graph

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
from publish_known import TOPICS, known_messages
from stderr_lines import StderrLines

N_KNOWN = 80  # per topic: within the publishers' history depth, so a burst loses nothing


def start_recorder(bag, topics, domain_id, chunk_size=1 << 20):
    argv = [sys.executable, "-m", "cartpole_sim.bags.recorder_node", "--ros-args",
            "-p", f"bag:={bag}", "-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]",
            "-p", f"chunk_size:={chunk_size}"]
    return subprocess.Popen(argv, env=graph_env(domain_id), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def rosbags_messages(bag):
    """topic -> list of messages decoded by rosbags from the bag's embedded definitions."""
    out, digests = {}, {}
    with Reader(bag) as reader:
        ts = get_typestore(Stores.EMPTY)
        for c in reader.connections:
            ts.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        for c in reader.connections:
            digests[c.topic] = (c.msgtype, c.digest, ts.hash_rihs01(c.msgtype), c.ext.offered_qos_profiles)
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(ts.deserialize_cdr(raw, conn.msgtype))
    return out, digests


def test_schema_text_has_dependencies_once_with_delimiters():
    text = ros2msg_schema("geometry_msgs/msg/WrenchStamped")
    assert text.count("=" * 80) == 4  # Header, Time, Wrench, Vector3: each once
    for dep in ("std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Wrench", "geometry_msgs/Vector3"):
        assert text.count(f"MSG: {dep}\n") == 1, dep


def test_known_messages_round_trip_through_rosbags(tmp_path, domain_id):
    bag = str(tmp_path / "known")
    rec = start_recorder(bag, TOPICS, domain_id)
    pub = subprocess.run([sys.executable, os.path.join(ROOT, "test", "publish_known.py"), "3", str(N_KNOWN)],
                         env=graph_env(domain_id), cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert pub.returncode == 0, pub.stderr
    time.sleep(0.5)
    rec.send_signal(signal.SIGTERM)
    _, err = rec.communicate(timeout=60)
    assert rec.returncode == 0, err
    msgs, digests = rosbags_messages(bag)
    expected = known_messages(3, N_KNOWN)
    assert {t: len(m) for t, m in msgs.items()} == {t: N_KNOWN for t in TOPICS}
    for got, want in zip(msgs["/cartpole/joint_states"], expected["/cartpole/joint_states"]):
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == want["stamp"]
        assert list(got.name) == want["name"]
        assert got.position.tolist() == want["position"] and got.velocity.tolist() == want["velocity"]
        assert got.effort.tolist() == want["effort"]
    for got, want in zip(msgs["/cartpole/camera/depth/image_raw"], expected["/cartpole/camera/depth/image_raw"]):
        assert got.encoding == "32FC1" and (got.height, got.width) == (6, 5)
        assert np.array_equal(np.frombuffer(got.data.tobytes(), np.float32).reshape(6, 5), want["depth"])
    for got, want in zip(msgs["/cartpole/fixation"], expected["/cartpole/fixation"]):
        assert got.point.x == want["z"]
    for got, want in zip(msgs["/cartpole/force"], expected["/cartpole/force"]):
        assert got.wrench.force.x == want["u"]
    for got, want in zip(msgs["/cartpole/episode"], expected["/cartpole/episode"]):
        assert got.status[0].message == want["kind"]
        assert {kv.key: kv.value for kv in got.status[0].values}["episode"] == str(want["episode"])
    # the embedded definitions hash to the type hashes recorded for each topic
    for topic, (msgtype, digest, computed, qos) in digests.items():
        assert digest == computed == type_hash(msgtype), topic
        assert qos and qos[0].reliability.name == "RELIABLE"
    # our own reader agrees
    ours = BagReader(bag)
    assert not ours.truncated
    z = [m.point.x for _, m in ours.messages([proto.FIXATION_TOPIC])]
    assert z == [w["z"] for w in expected["/cartpole/fixation"]]


def test_metadata_is_rosbag2_version_9(tmp_path, domain_id):
    bag = tmp_path / "graph"
    r = run_graph(GraphSpec(controller="zero", episodes=3, domain_id=domain_id, bag=str(bag)), timeout_s=120)
    with open(bag / "metadata.yaml") as f:
        info = yaml.safe_load(f)["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["graph_0.mcap"] and (bag / "graph_0.mcap").exists()
    for key in ("duration", "starting_time", "message_count", "topics_with_message_count",
                "compression_format", "compression_mode", "files", "custom_data", "ros_distro"):
        assert key in info, key
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts[proto.JOINT_STATES_TOPIC] == r["published"][proto.JOINT_STATES_TOPIC]
    assert counts[proto.FIXATION_TOPIC] == counts[proto.JOINT_STATES_TOPIC]
    assert counts[proto.FORCE_TOPIC] == r["controller_stats"]["answered"]
    assert info["message_count"] == sum(counts.values())
    # the trajectories a system identification reads: per episode, aligned, z = h + l0 sin(theta)
    episodes = BagReader(str(bag)).episodes()
    assert [e.steps for e in episodes] == [x["steps"] for x in r["results"]]
    for e in episodes:
        assert len(e.stamp_ns) == e.steps + 1  # frames, the failing one included
        assert np.allclose(e.z, e.state[:, 0] + np.sin(e.state[:, 2]))
        assert np.all(e.u == 0.0) and np.all(np.diff(e.stamp_ns) == 20_000_000)


@pytest.mark.parametrize("images", ["both"])
def test_recording_keeps_up_with_lockstep_images(tmp_path, domain_id, images):
    bag = tmp_path / "images"
    r = run_graph(GraphSpec(controller="lqr", sensor="depth", images=images, episodes=2,
                            domain_id=domain_id, bag=str(bag)), timeout_s=180)
    info = BagReader(str(bag)).info()
    for topic, n in r["published"].items():
        assert info["topics"][topic]["count"] == n, topic  # no message lost
    assert info["topics"][proto.FORCE_TOPIC]["count"] == r["controller_stats"]["answered"]
    assert r["recorder_stalls"] == 0 and r["steps_per_s"] > 50
    assert set(r["recorder_missing"].values()) == {0}
    print(f"lockstep with depth+rgb recorded: {r['steps_per_s']:.0f} steps/s")


def graph_with_recorder(domain_id, bag, chunk_size=None):
    """A long lockstep run recorded by run_graph's recorder, returned once its sim has started
    episodes (whatever the load); returns (run_graph, recorder pid, its StderrLines)."""
    from test_graph import children_of, cmdline

    argv = [sys.executable, os.path.join(ROOT, "scripts", "run_graph.py"), "--controller", "lqr",
            "--episodes", "1000", "--domain-id", str(domain_id), "--bag", bag]
    if chunk_size:
        argv += ["--bag-chunk-size", str(chunk_size)]
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err = StderrLines(p)
    try:
        err.wait_for("starting episodes", timeout_s=120)
    except AssertionError:
        p.kill()
        raise
    rec = [k for k in children_of(p.pid) if "recorder_node" in cmdline(k)]
    if not rec:
        p.kill()
        raise AssertionError("no recorder started")
    return p, rec[0], err


def stamps_ns(msgs):
    return np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs], dtype=np.int64)


@pytest.mark.parametrize("sig", [pytest.param(signal.SIGINT, marks=pytest.mark.slow), signal.SIGTERM])
def test_recorder_stopped_by_signal_closes_the_bag(tmp_path, spare_domain_id, sig):
    bag = str(tmp_path / "stopped")
    graph, recorder, lines = graph_with_recorder(spare_domain_id, bag)
    time.sleep(4)  # a few hundred frames recorded
    os.kill(recorder, sig)
    graph.wait(timeout=60)
    err = lines.text()
    assert graph.returncode == 1 and "'recorder' exited early with code 0" in err  # it closed cleanly
    assert os.path.exists(os.path.join(bag, "metadata.yaml"))
    msgs, _ = rosbags_messages(bag)
    stamps = stamps_ns(msgs[proto.JOINT_STATES_TOPIC])
    assert len(stamps) > 100
    # every frame up to the stop is there: consecutive stamps, 40 ms across an episode boundary
    assert set(np.diff(stamps).tolist()) <= {20_000_000, 40_000_000}
    with open(os.path.join(bag, "metadata.yaml")) as f:
        info = yaml.safe_load(f)["rosbag2_bagfile_information"]
    assert info["message_count"] == sum(len(m) for m in msgs.values())


def test_sigkilled_recorder_leaves_readable_chunks_and_repair_rebuilds(tmp_path, spare_domain_id):
    bag = str(tmp_path / "killed")
    graph, recorder, lines = graph_with_recorder(spare_domain_id, bag, chunk_size=16 * 1024)
    time.sleep(4)
    os.kill(recorder, signal.SIGKILL)
    graph.wait(timeout=60)
    assert graph.returncode == 1
    assert not os.path.exists(os.path.join(bag, "metadata.yaml"))
    reader = BagReader(bag)
    info = reader.info()
    assert info["truncated"] and info["topics"][proto.JOINT_STATES_TOPIC]["count"] > 100
    ran = reader.run_info()  # written when the file was opened: a killed bag still says what ran
    assert ran["controller"] and ran["sensor"] == "true" and float(ran["fixation"]) > 0
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "bag_info.py"), bag, "--repair", "--json"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert "recovered" in p.stdout
    after = json.loads(p.stdout.strip().splitlines()[-1])
    assert not after["truncated"] and after["messages"] == info["messages"]
    msgs, _ = rosbags_messages(bag)  # a complete bag again, for any rosbag2 reader
    stamps = stamps_ns(msgs[proto.JOINT_STATES_TOPIC])
    assert len(stamps) == info["topics"][proto.JOINT_STATES_TOPIC]["count"]
    assert set(np.diff(stamps).tolist()) <= {20_000_000, 40_000_000}
    assert repair(bag)["repaired"] is False  # nothing left to repair
    assert BagReader(bag).run_info() == ran
    with open(os.path.join(bag, "metadata.yaml")) as f:
        assert yaml.safe_load(f)["rosbag2_bagfile_information"]["custom_data"] == ran


def test_bag_info_json(tmp_path, domain_id):
    bag = tmp_path / "info"
    run_graph(GraphSpec(controller="zero", episodes=2, domain_id=domain_id, bag=str(bag)), timeout_s=120)
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "bag_info.py"), str(bag), "--json"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["episodes"] == 2 and out["duration_s"] > 0
    assert out["run"]["controller"] == "zero" and out["run"]["episodes"] == "2"  # what ran
    assert "run:" in p.stdout and "controller" in p.stdout
    assert out["topics"][proto.JOINT_STATES_TOPIC]["type"] == "sensor_msgs/msg/JointState"
    assert out["topics"][proto.JOINT_STATES_TOPIC]["count"] > 0
    # The recorder's progress events stop with the sim's frames: once a report triggered the
    # next (it counted itself), 50 a second until the 10 s drain limit closed the bag.
    last = {}
    for raw in BagReader(str(bag)).raw_messages():
        last[raw.topic] = raw.log_time_ns
    assert last[proto.EPISODE_ACK_TOPIC] - last[proto.JOINT_STATES_TOPIC] < 1e9, last
    missing = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "bag_info.py"), str(tmp_path / "nope")],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and "does not exist" in missing.stderr


def test_a_stalled_recorder_never_stops_the_sim_and_records_again_after(tmp_path, domain_id):
    """SIGSTOP the recorder for 8 s (a full disk, a swapped-out process) mid-run: the sim holds
    a frame for it at most ack_timeout_s (2 s), counts a stall, goes on without waiting for it,
    and the run ends with every episode; once resumed, the recorder records the rest of the run
    (the last episode's end event is in the bag)."""
    bag = str(tmp_path / "stalled")
    progress = tmp_path / "progress.json"
    times = {}

    def stall(pids):  # stop the recorder once episode 1 is over, resume it 8 s later
        now = time.monotonic()
        if "stopped" not in times and progress.exists():
            os.kill(pids["recorder"], signal.SIGSTOP)
            times["stopped"] = now
        elif "stopped" in times and "resumed" not in times and now - times["stopped"] > 8.0:
            os.kill(pids["recorder"], signal.SIGCONT)
            times["resumed"] = now

    r = run_graph(GraphSpec(controller="lqr", episodes=16, domain_id=domain_id, bag=bag,
                            sim_params={"progress_path": str(progress)}),
                  timeout_s=180, monitor=stall)
    assert "resumed" in times, "the run ended before the recorder was resumed; lengthen it"
    assert [x["steps"] for x in r["results"]] == [500] * 16
    assert r["recorder_stalls"] >= 1, {k: v for k, v in r.items() if k not in ("results", "latency_ms")}
    info = BagReader(bag).info()  # what the sim says the bag lacks is what it lacks
    assert all(info["topics"][t]["count"] == n - r["recorder_missing"][t] for t, n in r["published"].items())
    events = BagReader(bag).episode_events()
    assert 16 in events and events[16].get("steps") == 500, events.get(16)
