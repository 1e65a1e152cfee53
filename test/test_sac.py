"""SAC: the z-history env and observation, a tiny training run, the controller's checks."""
import os
import re

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cartpole_control.sac.z_history_env import env_episodes
from cartpole_control.sac.policy import DEFAULT_OBSERVATION, SacController, policy_path, shipped_observation
from cartpole_control.sac.z_history import ForceHistory, ZHistory
from cartpole_control.sac.z_history_env import ZHistoryEnv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_history_shifts_newest_last_and_clears():
    h = ZHistory(3)
    for z in (1.0, 2.0, 3.0, 4.0):
        obs = h.push(z)
    assert obs.tolist() == [2.0, 3.0, 4.0]
    h.clear()
    assert h.push(5.0).tolist() == [5.0, 5.0, 5.0]  # the first z of an episode fills it
    assert h.push(6.0).tolist() == [5.0, 5.0, 6.0]


def test_env_passes_the_checker_and_observes_true_z():
    env = ZHistoryEnv("true", 0.8)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (200,) and np.all(obs == obs[-1])
    s = env.sim.state
    assert obs[-1] == pytest.approx(s[0] + 0.8 * np.sin(s[2]), abs=1e-6)
    obs2, r, term, trunc, _ = env.step([0.0])
    assert obs2[-2] == pytest.approx(obs[-1]) and r in (0.0, 1.0)
    env.close()


def test_force_history_starts_at_zero_and_shifts_newest_last():
    f = ForceHistory(3)
    assert f.buf.tolist() == [0.0, 0.0, 0.0]
    f.push(0.5)
    assert f.push(-1.0).tolist() == [0.0, 0.5, -1.0]
    f.clear()
    assert f.buf.tolist() == [0.0, 0.0, 0.0]


def test_env_with_forces_observes_the_actions_that_led_to_the_frame():
    """forces=K: {"z": history, "u": the last K actions (force / limit)}, zeros after a reset;
    the training env adds the state for the critics and keeps both entries."""
    from cartpole_control.sac.z_history_env import WithState, newest_z

    env = ZHistoryEnv("true", 0.9, forces=4)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=5)
    assert obs["z"].shape == (200,) and obs["u"].tolist() == [0.0] * 4
    for a in (0.25, -0.5, 2.0):  # 2.0 is clipped to the limit, as the sim clamps the force
        obs, *_ = env.step([a])
    assert obs["u"].tolist() == [0.0, 0.25, -0.5, 1.0]
    assert newest_z(obs) == pytest.approx(env.sim.state[0] + 0.9 * np.sin(env.sim.state[2]), abs=1e-6)
    obs, _ = env.reset()
    assert obs["u"].tolist() == [0.0] * 4
    wrapped = WithState(env)
    obs, _ = wrapped.reset(seed=1)
    assert set(obs) == {"z", "u", "state"} and obs["u"].shape == (4,)
    env.close()


def test_controller_keeps_the_forces_it_sent_and_refuses_another_observation(tmp_path):
    """A z+u policy: act() appends each returned force / limit to the history the actor reads,
    reset() clears it; load(observation=...) refuses a policy that reads something else,
    naming both and the training flag."""
    from cartpole_control.sac.networks import make_sac
    from cartpole_control.sac.z_history_env import WithState

    env = ZHistoryEnv("true", 1.0, forces=3)
    make_sac(WithState(env), "true", [1.0] * 4, seed=0, buffer_size=10).save(tmp_path / "u3.zip")
    env.close()
    ctrl = SacController.load(str(tmp_path / "u3.zip"), observation="z+u3")
    assert ctrl.observation == "z+u3"
    sent = [ctrl.act(1.0 + 1e-4 * k) for k in range(3)]
    assert ctrl.forces.buf.tolist() == pytest.approx([u / 10.0 for u in sent])
    ctrl.reset()
    assert ctrl.forces.buf.tolist() == [0.0] * 3
    with pytest.raises(ValueError, match=r"trained on the observation 'z\+u3', not 'z'.*--forces"):
        SacController.load(str(tmp_path / "u3.zip"), observation="z")
    zenv = ZHistoryEnv("true", 1.0)
    make_sac(WithState(zenv), "true", [1.0] * 4, seed=0, buffer_size=10).save(tmp_path / "z.zip")
    zenv.close()
    assert SacController.load(str(tmp_path / "z.zip")).observation == "z"
    with pytest.raises(ValueError, match=re.escape(f"observation 'z', not '{DEFAULT_OBSERVATION}'")):
        SacController.load(str(tmp_path / "z.zip"), observation=DEFAULT_OBSERVATION)


def test_sac_node_refuses_a_policy_of_another_observation_at_start(tmp_path, domain_id):
    """The node (as a real process) requires its sensor's shipped observation by default (z+u10
    on true z, z+u50 on RGB): a policy on the z history alone exits 2 with the message."""
    import subprocess
    import sys

    from cartpole_control.sac.networks import make_sac
    from cartpole_control.sac.z_history_env import WithState
    from cartpole_sim.runtime.graph import graph_env

    zenv = ZHistoryEnv("true", 1.0)
    make_sac(WithState(zenv), "true", [1.0] * 4, seed=0, buffer_size=10).save(tmp_path / "z.zip")
    zenv.close()
    cmd = [sys.executable, "-m", "cartpole_control.nodes.sac_node", "--ros-args", "-p", f"policy_path:={tmp_path / 'z.zip'}"]
    p = subprocess.run(cmd, env=graph_env(domain_id), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert f"trained on the observation 'z', not '{DEFAULT_OBSERVATION}'" in p.stderr, p.stderr
    p = subprocess.run(cmd + ["-p", "sensor:=rgb"], env=graph_env(domain_id), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "trained on the observation 'z', not 'z+u50'" in p.stderr, p.stderr


@pytest.mark.parametrize("sensor", ["true", "depth", "rgb"])
def test_every_shipped_policy_reads_its_sensors_shipped_observation(sensor):
    """What the graph's SAC node requires by default is what the shipped files read: the last 10
    forces on true z and depth, the last 50 on RGB (and the rod's policies, where there are)."""
    from cartpole_sim.cells import POLE_MODELS

    assert shipped_observation(sensor) == {"true": "z+u10", "depth": "z+u10", "rgb": "z+u50"}[sensor]
    paths = [policy_path(sensor, l0, pole) for l0 in (1.0, 0.9, 0.8, 0.7) for pole in POLE_MODELS]
    shipped = [p for p in paths if os.path.exists(p)]
    assert len(shipped) >= 4, shipped
    for path in shipped:
        assert SacController.load(path).observation == shipped_observation(sensor), path
    with pytest.raises(ValueError, match="sensor must be one of"):
        shipped_observation("lidar")


class RandomForces:
    """Uniform random forces in [-10, 10] N, as a controller."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)

    def reset(self) -> None:
        pass

    def act(self, z_m: float) -> float:
        return float(self.rng.uniform(-10.0, 10.0))


@pytest.mark.slow  # 4,000 gradient steps, 1-1.5 minutes on 2 cores: run with -m slow
def test_a_tiny_budget_of_sac_on_the_z_history_beats_random_forces():
    """The shipped training (train_sac.py's networks and settings: the actor on the z history
    only, batch 64) on a 4,000-step budget at l0 = 1.0, true z: the deterministic policy,
    run as the controller node runs it, survives longer than uniform random forces from the
    same 10 initial states. About a minute on 2 cores."""
    import torch

    from cartpole_control.sac.networks import make_sac
    from cartpole_control.sac.z_features import feature_scales
    from cartpole_control.sac.z_history_env import WithState, random_force_histories

    torch.set_num_threads(1)
    z_env = ZHistoryEnv("true", 1.0)
    scales = feature_scales(random_force_histories(z_env, 2000, seed=1))
    env = WithState(z_env)
    env.reset(seed=0)
    model = make_sac(env, "true", scales, seed=0, buffer_size=4000)
    model.learn(4000)
    random_r = np.mean(env_episodes(z_env, RandomForces(), 10, seed=99))
    trained_r = np.mean(env_episodes(z_env, SacController(model), 10, seed=99))
    assert trained_r > 1.5 * random_r, (trained_r, random_r)
    env.close()


def test_controller_rejects_missing_and_incompatible_policies(tmp_path):
    with pytest.raises(FileNotFoundError, match="train_sac.py"):
        SacController.load(str(tmp_path / "none.zip"))
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a stable-baselines3 SAC policy"):
        SacController.load(str(bad))
    from stable_baselines3 import SAC

    from cartpole_control.sac.networks import make_sac
    from cartpole_control.sac.z_history_env import WithState

    env = ZHistoryEnv("true", 1.0, history=10)
    make_sac(WithState(env), "true", [1.0] * 4, seed=0, buffer_size=10).save(tmp_path / "h10.zip")
    with pytest.raises(ValueError, match=r"\(200,\) z history"):
        SacController.load(str(tmp_path / "h10.zip"))
    env.close()
    from cartpole_sim.plant.env import CartpoleEnv

    state_env = CartpoleEnv("state", 1.0)  # a policy on the full state: (4,), not a z history
    SAC("MlpPolicy", state_env, buffer_size=10, learning_starts=10, device="cpu").save(tmp_path / "state.zip")
    with pytest.raises(ValueError, match=r"\(200,\) z history"):
        SacController.load(str(tmp_path / "state.zip"))
    state_env.close()


def test_policy_path_names_the_cell():
    assert os.path.basename(policy_path("rgb", 0.8)) == "sac_rgb_l0_0.80.zip"


def test_sac_report_tables_every_shipped_cell_with_the_paper(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "scripts/sac_report.py", "--out", str(tmp_path), "--json"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    import json

    rows = json.loads(p.stdout.strip().splitlines()[-1])
    shipped = {(r["sensor"], r["fixation"]) for r in rows if r["name"].count("_") == 3}
    assert shipped == {(s, f) for s in ("true", "depth", "rgb") for f in (1.0, 0.9, 0.8, 0.7)}
    true1 = next(r for r in rows if r["name"] == "sac_true_l0_1.00")
    assert true1["paper"] == [500.0, 1.0] and len(true1["blocks"]) == 4
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    assert "| true | 1.0 |" in (tmp_path / "sac.md").read_text()


def test_a_policy_with_a_smoothing_window_reloads_with_its_basis(tmp_path):
    """The window is saved in the policy's zip (features_extractor_kwargs): the controller node
    loads the actor with the basis it was trained on; a policy without one keeps stride 1."""
    from cartpole_control.sac.networks import make_sac
    from cartpole_control.sac.z_features import difference_basis
    from cartpole_control.sac.z_history_env import WithState

    env = ZHistoryEnv("true", 1.0, forces=10)
    scales = [0.1, 0.01, 0.001, 0.0001]
    for window in (0, 32):
        make_sac(WithState(env), "true", scales, seed=0, buffer_size=10, window=window).save(tmp_path / f"w{window}.zip")
        actor = SacController.load(str(tmp_path / f"w{window}.zip")).model.policy.actor
        per_row = np.full(200, 0.1)
        per_row[[199, 198, 197, 196]] = scales
        expected = (difference_basis(200, 3, window) / per_row[:, None]).T
        assert np.allclose(actor.features_extractor.matrix.numpy(), expected, rtol=1e-5, atol=1e-3)
    env.close()


def test_validate_sac_scores_each_policy_on_the_validation_stream_and_refuses_a_missing_one():
    """scripts/validate_sac.py: one JSON line per policy, on the same validation episodes
    train_sac.py scores on (the shipped true-z l0 = 1.0 policy balances them); a missing file
    is a usage error (exit 2) naming it."""
    import json
    import subprocess
    import sys

    policy = os.path.join("cartpole_control", "policies", "sac_true_l0_1.00.zip")
    cmd = [sys.executable, "scripts/validate_sac.py", "--sensor", "true", "--fixation", "1.0", "--episodes", "2"]
    p = subprocess.run(cmd + [policy, policy], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rows = [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]
    assert len(rows) == 2 and rows[0] == rows[1]
    assert rows[0]["episodes"] == 2 and rows[0]["mean_reward"] == 500.0
    p = subprocess.run(cmd + ["no_such_policy.zip"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "no_such_policy.zip" in p.stderr


def test_the_paper_recipe_policy_loads_as_the_node_loads_it_and_reads_z_alone():
    from cartpole_control.sac.policy import SacController, policy_path, recipe_observation

    assert recipe_observation("rgb", "paper") == "z" and recipe_observation("rgb") == "z+u50"
    path = policy_path("true", 1.0, "uniform_rod", "paper")
    ctrl = SacController.load(path, 10.0, observation=recipe_observation("true", "paper"), pole_model="uniform_rod")
    ctrl.reset()
    u = [ctrl.act(0.01 * k) for k in range(5)]
    assert all(abs(x) <= 10.0 for x in u) and len(set(u)) > 1
    with pytest.raises(ValueError):  # it reads the z history alone, not the shipped z+u10
        SacController.load(path, 10.0, observation="z+u10", pole_model="uniform_rod")
