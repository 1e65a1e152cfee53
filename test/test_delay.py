"""Delay as a second limit (issue 34, item 3): the controller that answers d periods late, the
delayed plant, and the sampled bound |p|^(r0 + d) * Theorem 1 checked against H-infinity
synthesis on the sim's own linearization."""
import control
import numpy as np
import pytest

from cartpole_control.evaluation.delay import DelayedController
from cartpole_control.synthesis import limits
from cartpole_control.sysid.linear_model import LinearModel, delay_augment


class Echo:
    """A controller whose force is its measurement, counting resets."""
    def __init__(self):
        self.resets = 0

    def reset(self):
        self.resets += 1

    def act(self, m):
        return float(m)


@pytest.mark.parametrize("d", [0, 1, 3])
def test_the_force_at_frame_k_answers_frame_k_minus_d_and_nothing_is_measured_before_frame_d(d):
    c = DelayedController(Echo(), d)
    c.reset()
    got = [c.act(float(k + 1)) for k in range(8)]
    assert got == [0.0] * d + [float(k + 1) for k in range(8 - d)]


def test_a_lost_frame_shifts_nothing_the_last_force_is_held_and_reset_starts_over():
    c = DelayedController(Echo(), 2)
    c.reset()
    # frames 0, 1, 3, 4 arrive (2 is lost): at frame 3 the measurement of frame 1 is due,
    # at frame 4 the one of frame 2, which never came: the force of frame 3 is held
    assert [c.act(10.0 + k, frame=k) for k in (0, 1, 3, 4)] == [0.0, 0.0, 11.0, 11.0]
    assert c.act(15.0, frame=5) == 13.0
    c.reset()
    assert c.inner.resets == 2 and c.act(1.0) == 0.0 and c.act(2.0) == 0.0 and c.act(3.0) == 1.0


@pytest.mark.parametrize("bad", [-1, 1.5, True, "2"])
def test_a_delay_that_is_not_a_whole_number_of_periods_is_refused(bad):
    with pytest.raises((ValueError, TypeError)):
        DelayedController(Echo(), bad)


@pytest.mark.parametrize("d", [1, 2, 5])
def test_the_augmented_model_is_z_to_the_minus_d_times_the_plant(d):
    G = limits.discrete_plant(0.8)
    Gd = limits.delayed(G, d)
    assert Gd.nstates == G.nstates + d
    for w in (1e-3, 0.1, 1.0, 3.0):
        zk = np.exp(1j * w)
        assert complex(Gd(zk)) == pytest.approx(complex(G(zk)) * zk ** -d, rel=1e-9)
    model = LinearModel(G.A, G.B, G.C).with_input_delay(d)
    assert model.provenance["input_delay"] == d and model.A.shape == (G.nstates + d,) * 2
    assert np.array_equal(delay_augment(G.A, G.B, G.C, 0)[0], np.asarray(G.A))


def test_a_controller_with_feedthrough_delays_its_feedthrough_too():
    K = control.ss([[0.5]], [[1.0]], [[2.0]], [[3.0]], 0.02)  # D = 3: answers at once
    Kd = limits.delayed(K, 2)
    assert float(np.asarray(Kd.D)[0, 0]) == 0.0
    for w in (0.01, 0.5, 2.0):
        zk = np.exp(1j * w)
        assert complex(Kd(zk)) == pytest.approx(complex(K(zk)) * zk ** -2, rel=1e-9)


def test_the_zoh_cartpole_reaches_its_output_one_period_late_and_euler_later():
    assert limits.relative_degree(limits.discrete_plant(0.7)) == 1
    assert limits.relative_degree(limits.discrete_plant(0.7, discretization="euler")) == 2
    assert limits.relative_degree(limits.delayed(limits.discrete_plant(0.7), 3)) == 4


def test_theorem_1_is_the_sampled_bound_of_relative_degree_0_and_each_period_multiplies_by_p():
    poles, zeros = limits.poles_and_zeros(0.8)
    p = max(abs(x) for x in poles)
    assert limits.sampled_bound(poles, zeros, 0) == pytest.approx(limits.theorem1_bound(poles, zeros))
    b = [limits.sampled_bound(poles, zeros, 1, d) for d in range(4)]
    assert np.allclose(np.diff(np.log(b)), np.log(p))
    assert limits.sampled_bound([0.5, 1.0], zeros, 1, 3) == 1.0  # nothing unstable: no bound above 1


def _cart_poles_inside(G, to=0.95):
    """G with the cart's double pole at 1 moved to `to` (stable), the rest as it is."""
    ev, V = np.linalg.eig(np.asarray(G.A))
    ev = np.where(np.abs(ev - 1) < 1e-6, to, ev)
    return control.ss(np.real(V @ np.diag(ev) @ np.linalg.inv(V)), G.B, G.C, 0, G.dt)


@pytest.mark.parametrize("l0,d", [(1.0, 0), (1.0, 2), (0.7, 0), (0.7, 3)])
def test_the_sampled_bound_is_what_h_infinity_synthesis_reaches_without_poles_on_the_circle(l0, d):
    """With one unstable pole and none on the unit circle the bound is the minimum: a T-only
    H-infinity design on the delayed plant reaches it to 0.5%."""
    G = _cart_poles_inside(limits.discrete_plant(l0))
    bound = limits.sampled_bound(control.poles(G), control.zeros(G), limits.relative_degree(G), d)
    got = limits.achievable_T(limits.delayed(G, d), control_weight=1e-6, state_weight=1e-6)
    assert bound > limits.theorem1_bound(control.poles(G), control.zeros(G))
    assert got == pytest.approx(bound, rel=5e-3)


def test_on_the_cartpole_itself_synthesis_stays_above_the_bound_and_falls_toward_it():
    """The cart's double pole at 1 makes the bound an infimum: approached only as the control
    weight goes to 0 (the controller's gain at low frequency grows without bound)."""
    G = limits.discrete_plant(1.0)
    poles, zeros = limits.poles_and_zeros(1.0)
    bound = limits.sampled_bound(poles, zeros, 1, 0)
    got = [limits.achievable_T(G, control_weight=w, state_weight=1e-4) for w in (1e-3, 1e-4, 3e-5)]
    assert all(g >= bound for g in got)
    assert got[0] > got[1] > got[2]
    # one period of delay costs a factor |p| in what synthesis reaches as in the bound
    p = max(abs(x) for x in poles)
    g1 = limits.achievable_T(limits.delayed(G, 1), control_weight=1e-4, state_weight=1e-4)
    assert g1 / got[1] == pytest.approx(p, rel=0.01)


def test_a_delayed_graph_answers_each_frame_d_periods_late_and_its_bag_says_so(tmp_path, domain_id):
    """The controller node's `delay` through the graph (lockstep): the first d forces of every
    episode are 0 N, then the forces are those of the same H-infinity controller fed the same
    frames d periods late, in-process from the bag's own initial states; the bag's run record
    names the delay."""
    from cartpole_sim.bags.reader import BagReader
    from cartpole_sim.plant.simulation import Simulation
    from cartpole_sim.runtime.graph import GraphSpec, run_graph
    from cartpole_control.studies.shipped_controllers import shipped_controller

    d, bag = 2, tmp_path / "delayed"
    r = run_graph(GraphSpec(controller="hinf", sensor="true", fixation=0.9, episodes=3, seed=4, domain_id=domain_id,
                            bag=str(bag), controller_params={"delay": d}), timeout_s=180)
    reader = BagReader(str(bag))
    info = reader.run_info()
    assert (info["controller"], info["fixation"], info["controller.delay"]) == ("hinf", "0.9", str(d))
    sim = Simulation(fixation_m=0.9)
    ctrl = DelayedController(shipped_controller("hinf", "true", 0.9), d)
    try:
        for e in reader.episodes():
            assert np.all(e.u[:d] == 0.0) and np.any(e.u[d:] != 0.0)
            sim.start_episode(e.state[0])
            ctrl.reset()
            mine = []
            for k in range(len(e.u) - 1):
                mine.append(ctrl.act(sim.observe().z_m))
                if sim.step(mine[-1]) is not None:
                    break
            n = min(len(mine), 40)
            assert np.allclose(mine[:n], e.u[:n], atol=1e-6), (mine[:n], e.u[:n])
    finally:
        sim.close()
    assert r["controller_stats"]["measurements_rejected"] == 0 and len(r["results"]) == 3


def test_in_realtime_the_delay_holds_and_ros2_param_reads_it(tmp_path, domain_id, monkeypatch):
    """Realtime mode (50 Hz wall clock): the first force of every episode is 0 N with delay 1,
    and the running controller node answers a parameter query (what `ros2 param get
    /hinf_controller delay` asks) with its delay."""
    import threading

    import rclpy
    from rcl_interfaces.srv import GetParameters

    from cartpole_sim.bags.reader import BagReader
    from cartpole_sim.runtime.graph import GraphSpec, run_graph

    bag, out = tmp_path / "rt", {}
    spec = GraphSpec(controller="hinf", sensor="true", fixation=0.9, episodes=2, seed=1, mode="realtime",
                     domain_id=domain_id, bag=str(bag), controller_params={"delay": 1})
    t = threading.Thread(target=lambda: out.update(r=run_graph(spec, timeout_s=120)))
    t.start()
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        node = rclpy.create_node("delay_param_probe", context=ctx)
        client = node.create_client(GetParameters, "/hinf_controller/get_parameters")
        assert client.wait_for_service(timeout_sec=60), "the controller node never came up"
        future = client.call_async(GetParameters.Request(names=["delay"]))
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=10)
        assert future.result().values[0].integer_value == 1
    finally:
        rclpy.shutdown(context=ctx)
        t.join(timeout=150)
    assert len(out["r"]["results"]) == 2, out
    for e in BagReader(str(bag)).episodes():
        assert e.u[0] == 0.0 and np.any(e.u[1:] != 0.0)


def test_the_training_env_with_delay_shows_the_policy_what_the_deployed_node_gives_it():
    """ZHistoryEnv(delay=d): d steps of 0 N at the start, then each observation's newest z is
    the estimate of d frames before; the deployed DelayedController around a controller that
    reads the same newest z answers with the same forces from the same start."""
    from cartpole_control.sac.z_history_env import ZHistoryEnv, newest_z
    from cartpole_sim.plant.simulation import Simulation

    d, start = 3, np.array([0.01, 0.0, 0.02, 0.0])
    env = ZHistoryEnv("true", 0.9, delay=d)
    sim = Simulation(fixation_m=0.9)
    try:
        obs, _ = env.reset(options={"state": start})
        seen = [newest_z(obs)]
        assert env.sim.steps == d and np.all(obs == obs[-1])  # one estimate so far (frame 0's), padded
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, 30)
        for a in actions:
            obs, *_ = env.step([a])
            seen.append(newest_z(obs))
        # the same episode in the sim directly: 0 N for d frames, then the actions
        sim.start_episode(start)
        z = [sim.observe().z_m]
        for u in [0.0] * d + list(10.0 * actions):
            sim.step(u)
            z.append(sim.observe().z_m)
        assert np.allclose(seen, np.asarray(z[:len(seen)], np.float32), atol=1e-7)
    finally:
        env.close()
        sim.close()


def test_a_delayed_training_config_names_its_policy_and_flags():
    from cartpole_control.sac.training import TrainingConfig

    c = TrainingConfig(delay=2)
    assert c.variant("true") == "_d2" and "--delay 2" in c.flags()
    with pytest.raises(ValueError):
        TrainingConfig(delay=-1)


@pytest.mark.slow  # 1-2 minutes on 2 quiet cores: run with -m slow
def test_the_delay_study_writes_its_report_and_limits_json_gets_the_delay_entries(tmp_path):
    """scripts/delay_study.py on one cell and two delays (few episodes): delay.{json,md,png}, and
    the limits report beside it rewritten with limits.json's "delay" entries in issue 34's shape."""
    import json
    import shutil
    import subprocess
    import sys

    root = __import__("os").path.dirname(__import__("os").path.dirname(__import__("os").path.abspath(__file__)))
    shutil.copy(f"{root}/reports/limits/limits.json", tmp_path / "limits.json")
    p = subprocess.run([sys.executable, f"{root}/scripts/delay_study.py", "--cells", "true:0.9", "--delays", "0", "1",
                        "--episodes", "2", "--choice-episodes", "1", "--graph-episodes", "0", "--out", str(tmp_path), "--store",
                        str(tmp_path / "store")], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    saved = json.loads((tmp_path / "delay.json").read_text())
    assert {(r["delay"], r["controller"]) for r in saved["cells"]} >= {(d, c) for d in (0, 1)
                                                                        for c in ("sac", "hinf", "hinf_delay_aware")}
    assert [b["delay"] for b in saved["bounds"]] == [0, 1] and saved["bounds"][1]["bound"] > saved["bounds"][0]["bound"]
    limits = json.loads((tmp_path / "limits.json").read_text())
    keys = {"sensor", "l0", "controller", "delay", "retrained", "mean_reward", "success_rate", "bound"}
    assert limits["delay"] and all(set(e) == keys for e in limits["delay"])
    assert {e["controller"] for e in limits["delay"]} <= {"sac", "hinf"}
    assert "## Delay as a second limit" in (tmp_path / "limits.md").read_text()
    assert (tmp_path / "delay.png").stat().st_size > 0 and "| 0.9 | 1 |" in (tmp_path / "delay.md").read_text()
    # the rows were kept: a rerun reuses them
    assert list((tmp_path / "store").glob("rows_true_l0_0.90_*.json"))


def test_limits_json_takes_the_delay_entries_in_issue_34s_shape_and_keeps_them_on_a_rewrite(tmp_path):
    """The delay study's rows become limits.json's "delay" entries (SAC and H-infinity, retrained or
    not); rewriting the limits report without new entries keeps them."""
    import json
    import os
    import shutil

    from cartpole_control.studies import delay_study, local_loops

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    shutil.copy(os.path.join(root, "reports", "limits", "limits.json"), tmp_path / "limits.json")
    rows = [{"sensor": "true", "l0": 0.8, "delay": 2, "controller": c, "bound": 3.37, "mean_reward": m,
             "success_rate": m / 500, "stderr": 1.0} for c, m in (("sac", 27.0), ("hinf", 390.0),
                                                                  ("hinf_delay_aware", 36.8), ("sac_retrained", 100.0))]
    entries = delay_study.limits_entries(rows)
    assert [(e["controller"], e["retrained"]) for e in entries] == [("sac", False), ("hinf", False), ("hinf", True),
                                                                    ("sac", True)]
    local_loops.with_delay(str(tmp_path), entries)
    saved = json.loads((tmp_path / "limits.json").read_text())
    assert saved["delay"] == entries and "| true | 0.8 | 2 | 3.37 | hinf | yes | 36.8 |" in (tmp_path / "limits.md").read_text()
    local_loops.write_report(saved["cells"], saved["long_horizon"], str(tmp_path), saved["command"], saved["graph"])
    assert json.loads((tmp_path / "limits.json").read_text())["delay"] == entries
