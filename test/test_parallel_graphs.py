"""Two graphs on one host, as users start them: two terminals, two sweeps, a graph started
outside the domain locks beside one. Each must finish with what it gets alone, or refuse
clearly; none may act on the other's messages.

The excitation controller makes a run's rewards depend on every force the sim applies (a
random force each frame from its seed, episodes that end after 20-60 steps), so a foreign
force applied, a frame lost or a step taken without a force all change them.
"""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from stderr_lines import StderrLines

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUN_GRAPH = os.path.join(ROOT, "scripts", "run_graph.py")
SWEEP = os.path.join(ROOT, "scripts", "sweep.py")


# What this file tests is isolation, not timing: with three graphs on 2 loaded cores (CI) a
# controller was once not run for over the default 1 s, and a frame stepped with 0 N changes the
# rewards as a foreign force would. 20 s keeps a stall from reading as a leak. (A frame that
# waited the whole 20 s was a lost message: the shared-domain nodes now read with deep
# histories, protocol.reader_qos.)
LOCKSTEP_TIMEOUT_S = "20"


def excitation(seed, episodes, *extra):
    return [sys.executable, RUN_GRAPH, "--controller", "excitation", "--episodes", str(episodes),
            "--seed", str(seed), "--lockstep-timeout", LOCKSTEP_TIMEOUT_S, "--quiet", *extra]


def result(stdout):
    return json.loads(stdout.strip().splitlines()[-1])


def fingerprint(r):
    """What a run's rewards are: the mean over its episodes and the steps they took."""
    return r["episodes"], r["mean_reward"], r["steps"]


# "shared" runs beside the long run in its domain: long enough (several seconds of steps) that
# the two graphs' endpoints are matched while it steps. 20 episodes (about 0.8 s of steps) once
# ended before discovery matched them, and neither counted a foreign message.
RUNS = {"short_1": (1, 20), "short_2": (2, 20), "shared": (2, 200)}
LONG_SEED = 3  # the run that shares its domain until it is interrupted


@pytest.fixture(scope="module")
def alone():
    """Each run's rewards when it is the only graph on the host."""
    out = {}
    for name, (seed, episodes) in RUNS.items():
        p = subprocess.run(excitation(seed, episodes), capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr[-2000:]
        out[name] = result(p.stdout)
    return out


def wait_for_announce(p, timeout_s=60):
    """Read the launcher's stderr until it prints its domain; returns that line."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        if "ROS domain" in line:
            return line
    raise AssertionError("run_graph never announced its domain")


def test_two_run_graphs_at_once_take_two_domains_and_get_what_each_gets_alone(alone):
    ps = {name: subprocess.Popen(excitation(*RUNS[name]), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True) for name in ("short_1", "short_2")}
    got = {}
    for name, p in ps.items():
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-2000:]
        got[name] = result(out)
    assert got["short_1"]["domain_id"] != got["short_2"]["domain_id"]
    for name, r in got.items():
        assert fingerprint(r) == fingerprint(alone[name])
        assert r["foreign_total"] == 0 and r["lockstep_timeouts"] == 0 and r["future_forces"] == 0


def test_an_explicit_domain_another_graph_holds_fails_at_once_naming_the_holder(spare_domain_id):
    holder = subprocess.Popen([sys.executable, RUN_GRAPH, "--controller", "lqr", "--episodes", "1000",
                               "--domain-id", str(spare_domain_id), "--quiet"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_announce(holder)
        t0 = time.monotonic()
        p = subprocess.run(excitation(1, 5, "--domain-id", str(spare_domain_id)), capture_output=True, text=True,
                           timeout=60)
        took = time.monotonic() - t0
    finally:
        holder.kill()
        holder.wait()
    assert p.returncode == 3 and took < 5.0, (p.returncode, took, p.stderr[-2000:])
    assert f"ROS domain {spare_domain_id} is held by another live graph" in p.stderr
    assert f"pid {holder.pid}" in p.stderr and "is free" in p.stderr
    assert not p.stdout  # no node was started, no result line


@pytest.mark.slow  # about a minute, and the two shared-domain graphs are load-sensitive: run with -m slow
def test_beside_a_graph_started_outside_the_locks_one_refuses_and_one_shares_without_mixing(
        spare_domain_id, alone):
    """The long run joins a domain without its lock (--shared-domain: as a graph started by
    hand, or by another user, would be there) and runs until it is interrupted, so it is
    still there whatever the load. A graph started there normally finds its nodes and
    refuses; one told to share it runs beside it. Both that run get exactly their rewards
    alone (the long one: as many episodes of its seed, run alone afterwards): each counts
    the other's messages and acts on none."""
    domain = str(spare_domain_id)
    # not --quiet: the test waits for its sim's "starting episodes" (its nodes are all up)
    long = subprocess.Popen([a for a in excitation(LONG_SEED, 100_000, "--domain-id", domain, "--shared-domain")
                             if a != "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    long_err = StderrLines(long)
    try:
        long_err.wait_for("starting episodes", timeout_s=120)
        refused = subprocess.Popen(excitation(1, 5, "--domain-id", domain), stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
        shared = subprocess.Popen(excitation(*RUNS["shared"], "--domain-id", domain, "--shared-domain"),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        out_r, err_r = refused.communicate(timeout=120)
        out_s, err_s = shared.communicate(timeout=300)
        assert long.poll() is None, "the long run ended before the others were done"
        long.send_signal(signal.SIGINT)
        out_l = long.stdout.read()
        long.wait(timeout=60)
        err_l = long_err.text()
    finally:
        long.kill()
    assert refused.returncode == 3, err_r[-2000:]
    assert f"ROS domain {domain} already has nodes of another graph" in err_r and "cartpole_sim" in err_r
    assert shared.returncode == 0 and long.returncode == 130, (err_s[-2000:], err_l[-2000:])
    r_shared, r_long = result(out_s), result(out_l)
    assert r_long["interrupted"] and r_shared["domain_id"] == r_long["domain_id"] == spare_domain_id
    for r in (r_shared, r_long):  # a frame stepped with 0 N (no force within 1 s) changes the rewards
        assert r["lockstep_timeouts"] == 0, json.dumps(r)
    assert fingerprint(r_shared) == fingerprint(alone["shared"]), json.dumps(r_shared)
    assert r_long["episodes"] >= 20  # it stepped all the while the others ran
    p = subprocess.run(excitation(LONG_SEED, r_long["episodes"]), capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    alone_long = result(p.stdout)  # "steps" of the interrupted run count its unfinished episode
    assert (r_long["episodes"], r_long["mean_reward"]) == (alone_long["episodes"], alone_long["mean_reward"])
    for r in (r_shared, r_long):
        assert r["foreign_total"] > 0  # they did meet
        assert r["lockstep_timeouts"] == 0 and r["stale_forces"] == 0 and r["future_forces"] == 0


def test_two_sweeps_at_once_get_what_each_gets_alone(tmp_path):
    """The same two 1-cell sweeps (different seeds) alone, then together: identical records."""
    def sweep(seed, out):
        return [sys.executable, SWEEP, "--fixations", "0.7", "--sensors", "true", "--controllers", "hinf",
                "--episodes", "8", "--seeds", str(seed), "--out", str(out / "report"), "--bags", str(out / "bags"),
                "--store", str(out / "store")]

    def records(out):
        with open(out / "store" / "cells.jsonl") as f:
            return [json.loads(line) for line in f]

    for seed in (1, 2):
        subprocess.run(sweep(seed, tmp_path / f"alone{seed}"), check=True, capture_output=True, timeout=300)
    ps = [subprocess.Popen(sweep(seed, tmp_path / f"together{seed}"), stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True) for seed in (1, 2)]
    for p in ps:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-2000:]
    together = [records(tmp_path / f"together{seed}")[0] for seed in (1, 2)]
    assert together[0]["domain_id"] != together[1]["domain_id"]
    for seed, rec in zip((1, 2), together):
        [before] = records(tmp_path / f"alone{seed}")
        assert rec["rewards"] == before["rewards"]
        assert rec["valid"] and rec["foreign_messages"] == {} and rec["invalid_attempts"] == []
        assert rec["lockstep_timeouts"] == 0 and rec["stale_forces"] == 0


def test_a_shared_domain_graph_reads_with_deep_histories(monkeypatch):
    """The nodes of a graph on a shared domain read their lockstep topics with histories deep
    enough that the other graph's messages never evict one of theirs (protocol.reader_qos)."""
    from cartpole_sim.runtime import protocol as proto
    from cartpole_sim.runtime.node_table import graph_env

    assert graph_env(5, shared_domain=True)[proto.SHARED_DOMAIN_ENV] == "1"
    assert graph_env(5)[proto.SHARED_DOMAIN_ENV] == "0"
    monkeypatch.setenv(proto.SHARED_DOMAIN_ENV, "0")
    assert proto.reader_qos() is proto.HANDSHAKE_QOS and proto.HANDSHAKE_QOS.depth == 100
    monkeypatch.setenv(proto.SHARED_DOMAIN_ENV, "1")
    deep, images = proto.reader_qos(), proto.reader_qos(images=True)
    assert deep.depth == proto.SHARED_READER_DEPTH >= 100 * proto.HANDSHAKE_QOS.depth
    assert images.depth == proto.SHARED_IMAGE_READER_DEPTH and deep.reliability == proto.HANDSHAKE_QOS.reliability
