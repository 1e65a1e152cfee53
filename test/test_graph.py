"""The graph as real rclpy processes: lockstep, realtime, the reset protocol, bad input."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from stderr_lines import StderrLines

from cartpole_sim.runtime import graph
from cartpole_sim.runtime import protocol as proto
from cartpole_sim.runtime.graph import GraphSpec, graph_env, run_graph

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUN_GRAPH = os.path.join(ROOT, "scripts", "run_graph.py")


def frames_per_episode(result):
    """Frames (= controller answers) of each episode: one per step survived, plus the frame
    whose step failed (an episode that reaches 500 steps publishes frames 0..499)."""
    return {str(r["episode"]): r["steps"] + (r["reason"] != "max_steps") for r in result["results"]}


def assert_clean_protocol(result):
    stats = result["controller_stats"]
    assert stats["resets"] == result["episodes"]
    assert stats["reset_races"] == 0 and stats["dropped_before_start"] == 0
    assert stats["answered_per_episode"] == frames_per_episode(result)
    assert result["stale_forces"] == 0 and result["lockstep_timeouts"] == 0
    assert result["unacked_starts"] == 0


def test_lockstep_oracle_balances(domain_id):
    r = run_graph(GraphSpec(controller="lqr", episodes=2, domain_id=domain_id), timeout_s=120)
    assert r["episodes"] == 2 and r["mean_reward"] == 500.0 and r["success_rate"] == 1.0
    assert r["steps"] == 1000 and r["steps_per_s"] > 50
    assert_clean_protocol(r)


def test_reset_protocol_over_many_short_episodes_is_deterministic(domain_id):
    # 0 N: episodes end after ~50 steps, so the loop crosses many boundaries.
    spec = GraphSpec(controller="zero", episodes=15, seed=7, domain_id=domain_id)
    a = run_graph(spec, timeout_s=120)
    assert a["episodes"] == 15 and 20 < a["mean_reward"] < 120 and a["success_rate"] == 0.0
    assert_clean_protocol(a)
    spec.domain_id = None  # a free one
    b = run_graph(spec, timeout_s=120)
    assert a["results"] == b["results"]  # lockstep with a fixed seed is deterministic


def test_depth_images_in_the_loop(domain_id):
    r = run_graph(GraphSpec(controller="lqr", sensor="depth", fixation=0.8, episodes=1,
                            domain_id=domain_id), timeout_s=120)
    assert r["images"] == ["depth"] and r["mean_reward"] == 500.0
    assert_clean_protocol(r)


def test_realtime_mode_holds_50_hz(domain_id):
    r = run_graph(GraphSpec(controller="lqr", mode="realtime", episodes=1, domain_id=domain_id),
                  timeout_s=120)
    assert r["mean_reward"] == 500.0
    # deadline-driven: the sim keeps 50 Hz on average however late the OS wakes it
    assert 48.0 <= r["achieved_rate_hz"] <= 50.5
    # late commands and missed periods are counted and reported; this machine's scheduling
    # (2 shared vCPUs, wake-ups up to ~50 ms late even for a bare sleep loop) makes a few %
    # of periods late, more under load: the bound only catches a broken loop
    assert r["late_commands"] < 0.25 * r["steps"] and r["missed_periods"] < 0.25 * r["steps"]
    assert r["step_lag_ms"]["p50"] < 5.0
    assert r["controller_stats"]["reset_races"] == 0


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_bad_forces_are_rejected_or_clamped_and_counted(domain_id, monkeypatch, mode):
    faulty = os.path.join(ROOT, "test", "faulty_controller.py")
    monkeypatch.setitem(graph.CONTROLLERS, "faulty", (faulty, "joint_states"))
    r = run_graph(GraphSpec(controller="faulty", episodes=2, domain_id=domain_id, mode=mode,
                            sim_params={"lockstep_timeout_s": 0.5}), timeout_s=120)
    assert r["episodes"] == 2  # the sim kept running
    assert r["forces_rejected"] == 4  # NaN, +inf, -inf, 1e9
    assert r["forces_clamped"] == 2  # +-50 N
    assert r["future_forces"] == 2  # 123 ns and 2e9 s: counted, and they block nothing after them
    assert r["mean_reward"] == 500.0  # the LQR's later answers were all accepted
    if mode == "lockstep":
        assert r["stale_forces"] == 1  # frame 2's stamp again, at frame 3
        assert r["lockstep_timeouts"] == 1  # the unanswered frame: stepped on with 0 N
    else:  # late answers to an earlier frame are stale too: a few on a loaded machine
        assert 1 <= r["stale_forces"] < 0.05 * r["steps"]


def test_a_lost_answer_costs_one_resend_not_a_0_n_step(domain_id, monkeypatch, tmp_path):
    """The faulty controller swallows frame 8 of episode 1 (as if its fixation or its force had
    been lost on the way). With a lockstep timeout far above the 0.5 s resend, the sim publishes
    the frame again, the controller answers it, and no frame is stepped with 0 N; the bag holds
    each frame once."""
    from cartpole_sim.bags.reader import BagReader

    faulty = os.path.join(ROOT, "test", "faulty_controller.py")
    monkeypatch.setitem(graph.CONTROLLERS, "faulty", (faulty, "joint_states"))
    bag = tmp_path / "resend"
    r = run_graph(GraphSpec(controller="faulty", episodes=2, domain_id=domain_id, bag=str(bag),
                            sim_params={"lockstep_timeout_s": 10.0}), timeout_s=120)
    assert r["lockstep_timeouts"] == 0 and r["frames_resent"] >= 1, r["frames_resent"]
    assert r["mean_reward"] == 500.0 and r["stale_forces"] == 1  # frame 2's stamp at frame 3, as before
    stats = r["controller_stats"]
    assert stats["answered_per_episode"] == frames_per_episode(r)  # frame 8 answered, once
    info = BagReader(str(bag)).info()
    assert info["topics"][proto.JOINT_STATES_TOPIC]["count"] == r["published"][proto.JOINT_STATES_TOPIC]
    assert info["topics"][proto.FORCE_TOPIC]["count"] == stats["answered"] + 3  # + the odd, future, stale ones


def start_node(module, params, domain_id):
    argv = [sys.executable, "-m", module, "--ros-args"]
    for k, v in params.items():
        argv += ["-p", f"{k}:={v}"]
    return subprocess.run(argv, env=graph_env(domain_id), cwd=ROOT, capture_output=True,
                          text=True, timeout=60)


@pytest.mark.parametrize("module,params,needle", [
    ("cartpole_sim.nodes.sim_node", {"fixation": 1.5}, "fixation"),
    ("cartpole_sim.nodes.sim_node", {"fixation": 0.0}, "fixation"),
    ("cartpole_sim.nodes.sim_node", {"mode": "fast"}, "mode"),
    ("cartpole_sim.nodes.sim_node", {"images": "thermal"}, "images"),
    ("cartpole_sim.nodes.sim_node", {"fixation": "high"}, "fixation"),
    ("cartpole_perception.perception_node", {"sensor": "lidar"}, "sensor"),
    ("cartpole_perception.perception_node", {"sensor": "depth", "fixation": 0.55}, "depth_l0_0.55.pt"),
    ("cartpole_perception.perception_node", {"fixation": -1.0}, "fixation"),
])
def test_bad_parameters_fail_at_start(module, params, needle, domain_id):
    p = start_node(module, params, domain_id)
    assert p.returncode == 2, p.stderr
    assert needle in p.stderr


def children_of(pid):
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def cmdline(pid):
    try:
        with open(f"/proc/{pid}/cmdline") as f:
            return f.read().replace("\0", " ")
    except OSError:
        return ""


def alive(pid):
    """Whether any thread of process `pid` is still running. Not the leader's state alone: a
    killed process's leader can be a zombie while its other threads are still exiting, and its
    open files (the domain's lock among them) are only closed when the last thread has gone
    (CI once saw the lock held with every leader a zombie)."""
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return False
    for tid in tids:
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] != "Z":
                    return True
        except OSError:
            continue
    return False


def _default_sigint():
    # A shell starting the test run in the background (`cmd &`) makes SIGINT ignored, and
    # children inherit that: give run_graph the default disposition a terminal would.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_long_run(domain_id, quiet=True):
    p = subprocess.Popen([sys.executable, RUN_GRAPH, "--controller", "lqr", "--episodes", "1000",
                          "--domain-id", str(domain_id)] + (["--quiet"] if quiet else []),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_default_sigint)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        kids = children_of(p.pid)
        # both nodes exec'd (their command lines are the nodes', not the launcher's copy): a child
        # is only covered by PR_SET_PDEATHSIG once its pre-exec setup has run, and a launcher
        # killed between a fork and that setup leaves the child orphaned (a full test run once hit it)
        if len(kids) == 2 and all("--ros-args" in cmdline(k) for k in kids):
            return p, kids
        time.sleep(0.2)
    p.kill()
    raise AssertionError("run_graph did not start its nodes")


def test_run_graph_stops_everything_when_a_node_dies(spare_domain_id):
    p, kids = start_long_run(spare_domain_id)
    time.sleep(4)  # let it run
    controller = next(k for k in kids if "lqr_node" in cmdline(k))
    os.kill(controller, signal.SIGKILL)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 1
    assert "'controller'" in err and "exited early" in err
    time.sleep(0.5)
    assert not any(alive(k) for k in kids)


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_run_graph_interrupted_stops_everything_and_keeps_its_result(spare_domain_id, sig, code):
    """Ctrl-C or SIGTERM: every node stops, and the last stdout line still gives the episodes
    finished before the signal, marked interrupted."""
    p, kids = start_long_run(spare_domain_id, quiet=False)
    lines = StderrLines(p)
    try:
        lines.wait_for(" steps (max_steps)", timeout_s=120)  # the sim logs its first episode's end
        p.send_signal(sig)
        p.wait(timeout=60)  # nodes get 20 s of grace after SIGTERM
    except (AssertionError, subprocess.TimeoutExpired):
        p.kill()  # never leave a graph running into the next tests
        raise
    out, err = p.stdout.read(), lines.text()
    assert p.returncode == code and "interrupted" in err, err[-2000:]
    result = json.loads(out.strip().splitlines()[-1])
    assert result["interrupted"] is True and result["episodes"] >= 1 and result["mean_reward"] == 500.0
    assert result["steps"] >= 500 * result["episodes"]
    time.sleep(0.5)
    assert not any(alive(k) for k in kids)


def test_run_graph_prints_json_last():
    p = subprocess.run([sys.executable, RUN_GRAPH, "--controller", "lqr", "--episodes", "1", "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    result = json.loads(p.stdout.strip().splitlines()[-1])
    for key in ("episodes", "mean_reward", "success_rate", "steps", "steps_per_s", "wall_s",
                "domain_id", "run_id", "foreign_total", "stderr"):
        assert key in result
    # without --domain-id: a free id, printed with the line that shows the graph from elsewhere
    assert f"ROS_DOMAIN_ID={result['domain_id']} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ros2 topic list" in p.stderr
    assert result["episodes"] == 1 and result["mean_reward"] == 500.0


def test_run_graph_refuses_bad_arguments():
    p = subprocess.run([sys.executable, RUN_GRAPH, "--fixation", "1.2"], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and "fixation" in p.stderr
    for argv, says in ((["--force-duty", "0"], "--force-duty must be in (0, 1]"),
                       (["--controller", "hinf", "--sac-recipe", "paper"], "apply to --controller sac only"),
                       (["--controller", "sac", "--sac-policy", "/no/such.zip"], "no such file")):
        p = subprocess.run([sys.executable, RUN_GRAPH] + argv, capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and says in p.stderr, (argv, p.stderr[-500:])


def test_the_sim_node_applies_the_paper_codes_actuator_when_asked():
    """--force-duty 0.2 reaches the sim node (its start-up line names it), and the LQR
    designed for the held force, given a fifth of the impulse, no longer scores what it
    scores with the force held (500 in the first episode from seed 3)."""
    runs = {}
    for duty in ("1", "0.2"):
        p = subprocess.run([sys.executable, RUN_GRAPH, "--controller", "lqr", "--episodes", "1", "--seed", "3",
                            "--force-duty", duty], capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr[-2000:]
        assert f"force_duty={duty}" in p.stderr
        runs[duty] = json.loads(p.stdout.strip().splitlines()[-1])["mean_reward"]
    assert runs["1"] == 500.0 and runs["0.2"] != runs["1"], runs


@pytest.mark.parametrize("controller, sensor, fixation", [
    ("hinf", "true", 1.0), ("sac", "true", 1.0), pytest.param("sac", "true", 0.9, marks=pytest.mark.slow), ("hinf", "depth", 1.0),
    pytest.param("sac", "depth", 1.0, marks=pytest.mark.slow), ("mpc", "true", 1.0), ("scheduled", "true", 1.0)])
def test_shipped_controller_node_balances_in_the_graph(controller, sensor, fixation, domain_id):
    """The shipped H-infinity controller and SAC policy (z history and the last forces) for
    l0 = 1.0 on true z and on the depth CNN, the SAC policy for l0 = 0.9 on true z, and the MPC
    controller (OSQP in the node) and the gain-scheduled LQ controller for l0 = 1.0 on true z, each in
    its node as a real process in the lockstep graph (depth: the sim renders, the perception
    node runs the shipped CNN), from the paper's initial states (U[-0.05, 0.05]^4; seed 7,
    which neither design nor training used)."""
    from cartpole_sim.runtime.graph import GraphSpec, run_graph

    res = run_graph(GraphSpec(controller=controller, sensor=sensor, fixation=fixation, episodes=10, seed=7,
                              domain_id=domain_id), timeout_s=240 if sensor == "true" else 400)
    assert res["lockstep_timeouts"] == 0 and res["stale_forces"] == 0, res
    assert res["success_rate"] >= 0.8, res
    assert res["mean_reward"] >= 450, res


@pytest.mark.parametrize("node, missing, made_by", [
    ("cartpole_control.nodes.hinf_node", "hinf_n4sid_true_l0_0.55.json", "scripts/synthesize.py"),
    ("cartpole_control.nodes.sac_node", "sac_true_l0_0.55.zip", "scripts/train_sac.py"),
    ("cartpole_control.nodes.mpc_node", "mpc_true_l0_0.55.json", "scripts/design_mpc.py"),
    ("cartpole_control.nodes.scheduled_node", "mpc_true_l0_0.55.json", "scripts/design_mpc.py")])
def test_controller_node_without_its_file_fails_at_start_with_the_command(node, missing, made_by, domain_id):
    from cartpole_sim.runtime.graph import graph_env

    p = subprocess.run([sys.executable, "-m", node, "--ros-args", "-p", "fixation:=0.55"],
                       env=graph_env(domain_id), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert missing in p.stderr and made_by in p.stderr, p.stderr


def test_a_sigkilled_launcher_leaves_scratch_files_the_next_run_removes_and_frees_its_domain(spare_domain_id):
    """run_graph keeps its scratch files in graph.WORK_ROOT/<pid>_*; SIGKILL of the launcher
    leaves them (its nodes still stop: PR_SET_PDEATHSIG), and the next run removes them. Its
    domain id is free again once its nodes are gone (the kernel drops the lock)."""
    from cartpole_sim.runtime import domains

    domain_id = spare_domain_id
    p, kids = start_long_run(domain_id)
    assert not domains.is_free(domain_id)  # held by the launcher and its nodes
    mine = [d for d in os.listdir(graph.WORK_ROOT) if d.startswith(f"{p.pid}_")]
    assert len(mine) == 1
    p.kill()
    p.wait(timeout=30)
    deadline = time.monotonic() + 30
    while any(alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(alive(k) for k in kids), [(k, cmdline(k)) for k in kids if alive(k)]
    assert os.path.isdir(os.path.join(graph.WORK_ROOT, mine[0]))  # left behind by the kill
    assert domains.is_free(domain_id)  # not leaked
    r = run_graph(GraphSpec(controller="lqr", episodes=1, domain_id=domain_id), timeout_s=120)
    assert r["domain_id"] == domain_id
    assert not os.path.exists(os.path.join(graph.WORK_ROOT, mine[0]))


def test_a_node_started_after_its_launcher_died_exits_before_exec():
    """The pre-exec setup ties a node to the launcher that built it (PR_SET_PDEATHSIG); a node
    whose launcher is already gone when the setup runs (killed between the fork and the prctl,
    so no death signal will come) exits instead of running orphaned. Here the setup built by
    this process runs in the child of another one: that child must exit 1 without exec'ing."""
    setup = graph._child_setup(0)
    pid = os.fork()
    if pid == 0:  # the "other launcher": its child's parent is not the one setup was built in
        try:
            r = subprocess.run([sys.executable, "-c", "print('exec')"], preexec_fn=setup,
                               capture_output=True, timeout=30)
            os._exit(0 if (r.returncode, r.stdout) == (1, b"") else 3)
        except BaseException:
            os._exit(4)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    ran = subprocess.run([sys.executable, "-c", "print('exec')"], preexec_fn=setup, capture_output=True,
                         timeout=30)  # from its own launcher the node runs
    assert (ran.returncode, ran.stdout) == (0, b"exec\n")
