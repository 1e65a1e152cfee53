"""The parts that keep two graphs on one host apart, without ROS: the domain locks
(domains.py), the run identity (run_identity.py) and the check for another graph's nodes
(foreign_nodes.py)."""
import json
import os
import signal
import subprocess
import sys

import pytest

from cartpole_sim.runtime import domains
from cartpole_sim.runtime.foreign_nodes import DISCOVERY_SETTLE_S, GUARDED, ForeignNodeCheck, foreign_nodes, parse_expected
from cartpole_sim.runtime.run_identity import ClockGate, RunIdentity, clock_stamp, header_of, new_run_id, run_of

HOLD = """
import sys, time
from cartpole_sim.runtime import domains
lease = domains.acquire(int(sys.argv[1]), run_id="run_other", directory=sys.argv[2])
print("held", flush=True)
time.sleep(60)
"""


def hold_in_other_process(domain_id, directory):
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(domain_id), directory], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    return p


def test_an_id_held_by_a_live_process_is_refused_naming_the_holder_and_a_free_id(tmp_path):
    d = str(tmp_path)
    p = hold_in_other_process(5, d)
    try:
        assert not domains.is_free(5, d) and domains.is_free(6, d)
        with pytest.raises(domains.DomainTaken) as e:
            domains.acquire(5, directory=d)
        msg = str(e.value)
        assert "ROS domain 5" in msg and f"pid {p.pid}" in msg and "run_other" in msg
        assert e.value.holder["pid"] == p.pid and e.value.free == 1  # the first free id of the pool
        assert f"--domain-id {e.value.free} is free" in msg
        with domains.acquire(directory=d) as lease:  # without an id: any but 5
            assert lease.domain_id != 5 and lease.domain_id in domains.POOL
            assert json.loads(open(lease.path).read())["pid"] == os.getpid()
    finally:
        p.kill()
        p.wait()
    assert domains.is_free(5, d)  # a killed holder leaks nothing
    with domains.acquire(5, directory=d) as lease:
        assert lease.domain_id == 5


def test_a_process_asking_again_for_an_id_it_holds_gets_a_nested_lease(tmp_path):
    d = str(tmp_path)
    outer = domains.acquire(7, directory=d)
    inner = domains.acquire(7, directory=d)
    assert inner.fd == outer.fd
    auto = domains.acquire(directory=d)  # never an id this process already holds
    assert auto.domain_id != 7
    inner.release()
    assert not domains.is_free(7, d)  # the outer lease still holds it
    outer.release()
    outer.release()  # a second release is harmless
    assert domains.is_free(7, d)
    auto.release()


def test_the_lock_travels_to_children_and_outlives_the_launcher_until_they_exit(tmp_path):
    d = str(tmp_path)
    lease = domains.acquire(9, directory=d)
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"], pass_fds=(lease.fd,))
    lease.release()  # the launcher is gone; its node still runs
    try:
        assert not domains.is_free(9, d)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    assert domains.is_free(9, d)


def test_bad_ids_and_a_full_pool_are_clear_errors(tmp_path):
    d = str(tmp_path)
    with pytest.raises(ValueError, match="0..101"):
        domains.acquire(102, directory=d)
    p = hold_in_other_process(4, d)
    try:
        with pytest.raises(domains.DomainTaken, match="every ROS domain id of 4..4 is held"):
            domains.acquire(directory=d, pool=range(4, 5))
    finally:
        p.kill()
        p.wait()


def test_the_lock_directory_is_per_user_and_can_be_set(monkeypatch, tmp_path):
    monkeypatch.setenv("CARTPOLE_DOMAIN_LOCKS", str(tmp_path / "x"))
    assert domains.lock_dir() == str(tmp_path / "x")
    monkeypatch.delenv("CARTPOLE_DOMAIN_LOCKS")
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    assert domains.lock_dir() == str(tmp_path / "cartpole_domains")
    monkeypatch.delenv("XDG_RUNTIME_DIR")
    assert domains.lock_dir().endswith(f"cartpole_domains-{os.getuid()}")
    assert domains.introspect_hint(12) == "ROS_DOMAIN_ID=12 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ros2 topic list"


def test_run_identity_stamps_frames_and_counts_other_runs_by_topic():
    run = new_run_id()
    assert run.startswith("run_") and len(run) == 16 and run != new_run_id()
    me = RunIdentity(run)
    assert me.frame() == run and me.frame("camera_optical_frame") == f"{run}/camera_optical_frame"
    assert run_of(me.frame("camera_optical_frame")) == run
    assert me.admit(run, "/a") and me.admit(f"{run}/camera_optical_frame", "/a")
    assert not me.admit("", "/a") and not me.admit("run_other", "/a") and not me.admit("camera_optical_frame", "/b")
    assert not me.admit(run + "x", "/b")  # a prefix is not the run
    assert me.foreign == {"/a": 2, "/b": 2} and me.foreign_total == 4
    anyone = RunIdentity("")  # a node started by hand: bare frames, takes everything
    assert anyone.frame("camera_optical_frame") == "camera_optical_frame" and anyone.admit("run_x", "/a")
    with pytest.raises(ValueError):
        RunIdentity("run/x")


def test_headers_are_read_from_serialized_messages():
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    m = WrenchStamped()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 3, 20_000_000, "run_abc/camera_optical_frame"
    assert header_of(serialize_message(m)) == (3_020_000_000, "run_abc/camera_optical_frame")
    c = Clock()
    c.clock.sec, c.clock.nanosec = 5, 7
    assert clock_stamp(serialize_message(c)) == 5_000_000_007
    with pytest.raises(ValueError):
        header_of(b"\x00\x00\x00\x00garbage")


def test_a_clock_is_recorded_only_with_a_joint_state_of_the_run_and_in_either_order():
    me = RunIdentity("run_a")
    gate = ClockGate(me, limit=4)
    assert gate.clock(100, "c100") is None  # held for its joint state
    assert gate.joint_state(100) == "c100"
    assert gate.joint_state(120) is None  # its clock comes after it
    assert gate.clock(120, "c120") == "c120"
    assert gate.clock(140, "mine") is None and gate.clock(140, "twin") is None  # a second of one stamp
    assert gate.clock(130, "foreign") is None
    assert gate.joint_state(140) == "mine"  # the older unclaimed clock is another run's
    assert me.foreign == {"/clock": 2}
    for t in range(200, 210):
        gate.clock(t, t)  # never claimed: only `limit` are held
    assert len(gate.pending) == 4 and me.foreign == {"/clock": 8}


def test_foreign_nodes_are_the_guarded_names_beyond_what_the_graph_started():
    mine = parse_expected("cartpole_sim,*_controller,cartpole_perception")
    assert foreign_nodes(["cartpole_sim", "hinf_controller", "cartpole_perception", "cartpole_live_view",
                          "_ros2cli_daemon_0", "intruder"], mine) == {}
    assert foreign_nodes(["cartpole_sim", "hinf_controller", "cartpole_perception", "cartpole_sim",
                          "lqr_controller", "cartpole_recorder"], mine) == {
        "cartpole_sim": 1, "*_controller": 1, "cartpole_recorder": 1}
    assert set(GUARDED) >= set(mine)
    with pytest.raises(ValueError, match="graph_nodes"):
        parse_expected("cartpole_sim,my_node")
    assert parse_expected("") == []


def test_the_foreign_node_check_waits_for_discovery_before_it_calls_a_domain_clear():
    """A graph named late by discovery is still found, and named whole: the check gives its
    verdict only once DISCOVERY_SETTLE_S has passed since the sim came up."""
    mine = parse_expected("cartpole_sim,*_controller")
    check = ForeignNodeCheck(mine, begin_s=100.0)
    assert check.verdict(100.5, ["cartpole_sim", "lqr_controller"]) is None  # may not be named yet
    assert check.verdict(100.6, ["cartpole_sim", "lqr_controller", "hinf_controller"]) is None
    assert check.verdict(100.0 + DISCOVERY_SETTLE_S, ["cartpole_sim", "lqr_controller"]) == {}
    assert check.verdict(100.0 + DISCOVERY_SETTLE_S, ["cartpole_sim", "lqr_controller", "hinf_controller",
                                                      "cartpole_sim"]) == {"cartpole_sim": 1, "*_controller": 1}
    assert ForeignNodeCheck(mine, begin_s=0.0, settle_s=0.0).verdict(0.0, ["cartpole_sim"]) == {}
    with pytest.raises(ValueError, match="settle_s"):
        ForeignNodeCheck(mine, begin_s=0.0, settle_s=-1.0)
