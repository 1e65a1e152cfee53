"""Faults and hostile input from outside the graph: a real graph, a stray process beside it.

Each test runs the lockstep H-infinity loop on true z at l0 = 1.0 with a fault, and checks that
the run finishes with every episode, that the sim counts exactly what was sent, and that the
episodes' rewards equal those of the same seeded run without the fault. The forgers carry the
graph's run id (RUN_ID), so the checks behind the run check are what catches them; the same
garbage without it is another run's, dropped by the run check alone.
"""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from cartpole_sim.runtime.graph import GraphSpec, graph_env, run_graph

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EPISODES = 30  # long enough (15,000 steps, about 12 s at the bench's 1,300 steps/s) for a helper's 3 s burst to land inside the run
RUN_ID = "run_faults"


STALL_EPISODES = 10  # the stall needs only an ended episode before it and episodes after it


def spec(domain_id, episodes=EPISODES):
    return GraphSpec(controller="hinf", sensor="true", fixation=1.0, episodes=episodes, seed=7,
                     domain_id=domain_id, run_id=RUN_ID)


@pytest.fixture(scope="module")
def clean_rewards(domain_id_module):
    r = run_graph(spec(domain_id_module), timeout_s=180)
    return [x["steps"] for x in r["results"]]


def run_beside(domain_id, argv):
    """Run the graph with a helper process started beside it; returns (result, helper stdout)."""
    helper = {}

    def start(pids):
        if "p" not in helper:
            helper["p"] = subprocess.Popen([sys.executable] + argv, env=graph_env(domain_id), cwd=ROOT,
                                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        r = run_graph(spec(domain_id), timeout_s=180, monitor=start)
        r["ended"] = time.monotonic()  # the monotonic clock is the host's: comparable across processes
    finally:
        p = helper.get("p")
        if p is not None:
            p.send_signal(signal.SIGTERM)
            out, err = p.communicate(timeout=30)
    assert p.returncode == 0, err[-2000:]
    return r, json.loads(out.strip().splitlines()[-1])


# slow (about a minute each): the garbage burst below forges acks too and checks them counted
@pytest.mark.slow
@pytest.mark.parametrize("as_controller", [False, True])
def test_forged_handshakes_are_counted_and_change_nothing(domain_id, clean_rewards, as_controller):
    argv = [os.path.join(ROOT, "test", "forge_handshakes.py"), "--run-id", RUN_ID] + (
        ["--as-controller"] if as_controller else [])
    r, sent = run_beside(domain_id, argv)
    assert [x["steps"] for x in r["results"]] == clean_rewards
    assert sum(sent.values()) > 0, "the forger sent nothing: it never matched the sim"
    assert r["handshakes_rejected"] == sent
    assert r["unacked_starts"] == 0 and r["controller_stats"]["reset_races"] == 0
    assert r["foreign_total"] == 0


def test_a_burst_of_garbage_on_every_topic_is_counted_and_changes_nothing(domain_id, clean_rewards):
    r, out = run_beside(domain_id, [os.path.join(ROOT, "test", "garbage_burst.py"), RUN_ID])
    assert out["burst_end"] < r["ended"] - 0.5, "the run ended before the burst was over; lengthen it"
    sent = out["sent"]
    assert [x["steps"] for x in r["results"]] == clean_rewards
    assert r["stale_forces"] + r["future_forces"] == sent["force"]
    assert sum(r["handshakes_rejected"].values()) == sent["ack"]
    c = r["controller_stats"]
    assert c["measurements_rejected"] + c["dropped_before_start"] == sent["fixation"], c
    assert c["events_rejected"] == sent["episode"] and c["reset_races"] == 0
    assert r["perception_stats"]["rejected_joint_states"] == sent["joint_states"]
    assert r["foreign_total"] == 0


def test_another_runs_messages_are_counted_and_never_applied(domain_id, clean_rewards):
    """The same burst without the run id (as another graph on the domain, or a tool, would
    send): every message is counted as another run's by the node it reached, by topic, and
    none reaches the checks behind (no stale forces, no rejected handshakes or measurements)."""
    r, out = run_beside(domain_id, [os.path.join(ROOT, "test", "garbage_burst.py")])
    assert out["burst_end"] < r["ended"] - 0.5, "the run ended before the burst was over; lengthen it"
    sent = out["sent"]
    assert [x["steps"] for x in r["results"]] == clean_rewards
    f = r["foreign_messages"]
    assert f["sim"] == {"/cartpole/force": sent["force"], "/cartpole/episode_ack": sent["ack"]}
    assert f["controller"] == {"/cartpole/fixation": sent["fixation"], "/cartpole/episode": sent["episode"]}
    # perception reads the episode events too (for its start acks)
    assert f["perception"] == {"/cartpole/joint_states": sent["joint_states"], "/cartpole/episode": sent["episode"]}
    assert r["foreign_total"] == sum(sent.values()) + sent["episode"]
    assert r["stale_forces"] + r["future_forces"] == 0 and sum(r["handshakes_rejected"].values()) == 0
    c = r["controller_stats"]
    assert c["measurements_rejected"] == c["events_rejected"] == 0
    assert r["perception_stats"]["rejected_joint_states"] == 0


# The stop outlasts the sim's default ack_timeout_s (2 s) plus two lockstep_timeout_s (1 s):
# the stop lands just after an episode ends, where the sim may first wait out the stopped
# controller's start ack, and only then time out on frames (with 3 s, the first lockstep timeout
# and the SIGCONT could coincide: 0 timeouts seen once in a loaded full run).
STALL_S = 2.0 + 2 * 1.0


@pytest.mark.parametrize("node", ["perception", pytest.param("controller", marks=pytest.mark.slow)])
def test_a_stopped_and_resumed_node_costs_frames_not_the_run(domain_id, node, tmp_path):
    """SIGSTOP perception or the controller for STALL_S mid-run (once the first episode has
    ended, however long the start-up took on a loaded machine), then SIGCONT: the lockstep sim
    steps on with 0 N after each lockstep_timeout_s (counted), and the run ends with every
    episode; the nodes' late answers to frames already stepped are counted as stale."""
    from cartpole_sim.experiments.sweep import read_progress

    progress = str(tmp_path / "progress.json")
    times = {}

    def stall(pids):
        now = time.monotonic()
        if "stopped" not in times and read_progress(progress) > 0:
            os.kill(pids[node], signal.SIGSTOP)
            times["stopped"] = now
        elif "stopped" in times and "resumed" not in times and now - times["stopped"] > STALL_S:
            os.kill(pids[node], signal.SIGCONT)
            times["resumed"] = now

    s = spec(domain_id, STALL_EPISODES)
    s.sim_params = {"progress_path": progress}
    r = run_graph(s, timeout_s=240, monitor=stall)
    assert "resumed" in times, "the run ended before the node was resumed"
    assert r["episodes"] == STALL_EPISODES and len(r["results"]) == STALL_EPISODES
    assert r["lockstep_timeouts"] >= 1, {k: r.get(k) for k in ("unacked_starts", "stale_forces")}
