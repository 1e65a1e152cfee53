"""SAC: the z-history env and observation, a tiny training run, the controller's checks."""
import os

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cartpole_control.sac import SacController, policy_path
from cartpole_control.z_history import ZHistory
from cartpole_control.z_history_env import ZHistoryEnv


def test_history_shifts_newest_last_and_clears():
    h = ZHistory(3)
    for z in (1.0, 2.0, 3.0, 4.0):
        obs = h.push(z)
    assert obs.tolist() == [2.0, 3.0, 4.0]
    h.clear()
    assert h.push(5.0).tolist() == [0.0, 0.0, 5.0]


def test_env_passes_the_checker_and_observes_true_z():
    env = ZHistoryEnv("true", 0.8)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (200,) and np.all(obs[:-1] == 0)
    s = env.sim.state
    assert obs[-1] == pytest.approx(s[0] + 0.8 * np.sin(s[2]), abs=1e-6)
    obs2, r, term, trunc, _ = env.step([0.0])
    assert obs2[-2] == pytest.approx(obs[-1]) and r in (0.0, 1.0)
    env.close()


def _mean_reward(env, act, episodes, seed):
    env.sim.seed(seed)
    out = []
    for _ in range(episodes):
        obs, _ = env.reset()
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(act(obs))
            total += r
            done = term or trunc
        out.append(total)
    return float(np.mean(out))


@pytest.mark.slow
def test_a_tiny_budget_of_sac_beats_a_random_policy_on_the_full_state():
    """The training settings learn: SAC with the shipped policies' settings (Appendix F, the
    networks of sac.policy_kwargs, batch 64) for 10,000 steps on the project's sim seen through
    its full state: the deterministic policy survives far longer than uniform random forces on
    the same 10 initial states. (On the z history the same budget does not beat random forces:
    see the README's SAC section.) Slow: about two minutes on 2 cores."""
    import torch
    from stable_baselines3 import SAC

    from cartpole_control.sac import policy_kwargs
    from cartpole_sim.env import CartpoleEnv

    torch.set_num_threads(1)
    env = CartpoleEnv("state", 1.0)
    env.reset(seed=0)
    model = SAC("MlpPolicy", env, learning_rate=3e-4, buffer_size=10000, batch_size=64, tau=0.005,
                gamma=0.99, ent_coef=0.2, learning_starts=1000, policy_kwargs=policy_kwargs(),
                seed=0, device="cpu")
    model.learn(10000)
    rng = np.random.default_rng(0)
    random_r = _mean_reward(env, lambda o: rng.uniform(-10, 10, 1), 10, seed=99)
    trained_r = _mean_reward(env, lambda o: model.predict(o, deterministic=True)[0], 10, seed=99)
    assert trained_r > 2 * random_r, (trained_r, random_r)
    env.close()


def test_controller_rejects_missing_and_incompatible_policies(tmp_path):
    with pytest.raises(FileNotFoundError, match="train_sac.py"):
        SacController.load(str(tmp_path / "none.zip"))
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a stable-baselines3 SAC policy"):
        SacController.load(str(bad))
    from stable_baselines3 import SAC

    env = ZHistoryEnv("true", 1.0, history=10)
    SAC("MlpPolicy", env, buffer_size=10, learning_starts=10, device="cpu").save(tmp_path / "h10.zip")
    with pytest.raises(ValueError, match=r"\(10,\)"):
        SacController.load(str(tmp_path / "h10.zip"))
    env.close()


def test_policy_path_names_the_cell():
    assert os.path.basename(policy_path("rgb", 0.8)) == "sac_rgb_l0_0.80.zip"
