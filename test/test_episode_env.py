"""Episode rules and the Gymnasium env."""
import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cartpole_control.synthesis.lqr import LqrController
from cartpole_sim.plant.env import OBSERVATIONS, CartpoleEnv
from cartpole_sim.plant.episode import MAX_STEPS, THETA_LIMIT, X_LIMIT, EpisodeRules
from cartpole_sim.plant.simulation import CLAMPED, OK, REJECTED, check_force


def test_initial_states_are_uniform_in_the_paper_box():
    rng = np.random.default_rng(0)
    x = np.array([EpisodeRules().initial_state(rng) for _ in range(4000)])
    assert np.abs(x).max() <= 0.05 and np.abs(x).max() > 0.049
    assert np.abs(x.mean(axis=0)).max() < 0.003  # mean 0, sd 0.05/sqrt(3)/sqrt(4000) = 4.6e-4


def test_end_reasons():
    r = EpisodeRules()
    assert r.end_reason([0.0, 0, 0, 0], 499) is None
    assert r.end_reason([0.0, 0, 0, 0], 500) == MAX_STEPS
    assert r.end_reason([0.61, 0, 0, 0], 10) == X_LIMIT
    assert r.end_reason([-0.61, 0, 0, 0], 10) == X_LIMIT
    assert r.end_reason([0.0, 0, math.radians(15.1), 0], 10) == THETA_LIMIT
    assert r.end_reason([0.0, 0, math.radians(14.9), 0], 10) is None
    assert r.end_reason([0.0, 0, -0.3, 0], 500) == THETA_LIMIT  # failure beats the step limit


@pytest.mark.parametrize("obs", OBSERVATIONS)
def test_env_passes_gymnasium_checker(obs):
    env = CartpoleEnv(obs=obs)
    check_env(env, skip_render_check=True)
    o, _ = env.reset(seed=0)
    assert env.observation_space.contains(o)


def test_env_is_seeded_and_rewards_steps_survived():
    env = CartpoleEnv("state")
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    assert np.array_equal(a, b)
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.array([0.0], dtype=np.float32))
        total += r
        steps += 1
        if term or trunc:
            break
    assert term and not trunc and info["end_reason"] in (X_LIMIT, THETA_LIMIT)
    assert total == info["steps"] == steps - 1  # the failing step earns nothing


def test_oracle_lqr_balances_for_500_steps_in_process():
    env = CartpoleEnv("state")
    lqr = LqrController()
    for seed in range(3):
        o, _ = env.reset(seed=seed)
        total = 0.0
        while True:
            o, r, term, trunc, info = env.step(np.array([lqr.act(o)], dtype=np.float32))
            total += r
            if term or trunc:
                break
        assert trunc and not term and total == 500.0


def test_z_observation_is_the_fixation_depth():
    env = CartpoleEnv("z", fixation_m=0.7)
    o, info = env.reset(options={"state": [0.1, 0.0, 0.2, 0.0]})
    assert o[0] == pytest.approx(0.1 + 0.7 * math.sin(0.2))


def test_bad_env_arguments():
    with pytest.raises(ValueError, match="obs"):
        CartpoleEnv("lidar")
    with pytest.raises(ValueError, match="fixation"):
        CartpoleEnv("z", fixation_m=1.5)


@pytest.mark.parametrize("value,expected", [
    (3.0, (3.0, OK)), (-10.0, (-10.0, OK)), (12.0, (10.0, CLAMPED)), (-500.0, (-10.0, CLAMPED)),
    (float("nan"), (0.0, REJECTED)), (float("inf"), (0.0, REJECTED)), (-float("inf"), (0.0, REJECTED)),
    (1e9, (0.0, REJECTED)), ("x", (0.0, REJECTED)),
])
def test_check_force(value, expected):
    assert check_force(value, 10.0, 1e4) == expected
