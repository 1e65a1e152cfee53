"""SAC on the full state: the reference that shows what observing only z costs the learner.

``train_state_baseline`` trains stable-baselines3's SAC with the settings of the z-history
runs (sac/networks.py: Appendix F's alpha 0.2, tau, gamma, lr, 256-256 ReLU; the batch size
given) on the project's Gymnasium env (cartpole_sim/plant/env.py) with observation = the true state
(h [m], h' [m/s], theta [rad], theta' [rad/s]) instead of the z history; then evaluates the
deterministic policy on episodes drawn from seed + 10,000 (never trained on). Nothing ships:
the episode log (sac/episode_log.py) goes to ``out_dir/episodes.csv``.
"""
from __future__ import annotations

import os
import time

import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from cartpole_sim.plant.env import CartpoleEnv

from cartpole_control.sac import episode_log
from cartpole_control.sac.networks import APPENDIX_F, NET_ARCH
from cartpole_control.sac.training import EVAL_SEED_OFFSET, ROOT

OUT_DIR = os.path.join(ROOT, "data", "sac_state")
ALPHA = 0.2  # entropy temperature (Appendix F, true and depth)
LEARNING_STARTS = 1000  # random-action steps before the first update
BLOCK = 5000  # env steps per block of the training curve
MIN_STEPS = LEARNING_STARTS  # a budget below this would never update the networks


class EpisodeLog(BaseCallback):
    """Rows (episode, env_steps, reward, wall_s [s]) of the finished episodes and a progress
    bar; the log is written to `path` when training ends."""

    def __init__(self, path: str, total: int) -> None:
        super().__init__()
        self.rows: list[tuple[int, int, int, float]] = []
        self.path, self.t0 = path, time.monotonic()
        self.bar = tqdm(total=total, unit="step", desc="sac(state)")

    def _on_step(self) -> bool:
        self.bar.update(1)
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self.rows.append((len(self.rows) + 1, self.num_timesteps, info["steps"], time.monotonic() - self.t0))
                self.bar.set_postfix(recent=f"{np.mean([r[2] for r in self.rows[-episode_log.WINDOW:]]):.0f}")
        return True

    def _on_training_end(self) -> None:
        self.bar.close()
        episode_log.write_log(self.path, self.rows)


def training_curve(steps: np.ndarray, rewards: np.ndarray, total: int, block: int = BLOCK) -> dict[str, float]:
    """{str(b): mean reward of the episodes ending in (b, b + block]} for the blocks below
    `total` env steps in which an episode ended (unrounded)."""
    means = episode_log.block_means(steps, rewards, total, block, digits=None)
    return {str(b): m for b, m in zip(range(0, total, block), means) if not np.isnan(m)}


def evaluate_state_policy(env: CartpoleEnv, model: SAC, episodes: int, seed: int) -> list[int]:
    """Rewards (steps survived) of the deterministic policy on `episodes` episodes of `env`, its
    sim seeded with seed + EVAL_SEED_OFFSET first."""
    env.sim.seed(seed + EVAL_SEED_OFFSET)
    rewards = []
    for _ in range(episodes):
        obs, _ = env.reset()
        done, total = False, 0
        while not done:
            obs, r, term, trunc, _ = env.step(model.predict(obs, deterministic=True)[0])
            total, done = total + int(r), term or trunc
        rewards.append(total)
    return rewards


def check_budget(steps: int, eval_episodes: int) -> None:
    """ValueError for steps < MIN_STEPS env steps or eval_episodes < 1."""
    if steps < MIN_STEPS or eval_episodes < 1:
        raise ValueError(f"--steps >= {MIN_STEPS} and --eval-episodes >= 1")


def train_state_baseline(fixation_m: float = 1.0, steps: int = 20_000, batch_size: int = 64, eval_episodes: int = 20,
                         seed: int = 0, out_dir: str = OUT_DIR) -> dict:
    """Train and evaluate (module docstring); returns {observation, fixation, env_steps, wall_s [s]
    of training, seed, batch_size, train_mean_reward_per_5000_steps, eval_mean_reward,
    eval_success_rate}. ValueError from check_budget."""
    check_budget(steps, eval_episodes)
    torch.set_num_threads(1)
    os.makedirs(out_dir, exist_ok=True)
    env = CartpoleEnv("state", fixation_m)
    env.reset(seed=seed)
    model = SAC("MlpPolicy", env, buffer_size=steps, batch_size=batch_size, ent_coef=ALPHA,
                learning_starts=LEARNING_STARTS, policy_kwargs={"net_arch": list(NET_ARCH)}, seed=seed, device="cpu",
                **APPENDIX_F)
    log = EpisodeLog(os.path.join(out_dir, "episodes.csv"), steps)
    t0 = time.monotonic()
    model.learn(steps, callback=log)
    wall = time.monotonic() - t0
    curve = training_curve(np.array([r[1] for r in log.rows]), np.array([r[2] for r in log.rows], float), steps)
    try:
        evals = evaluate_state_policy(env, model, eval_episodes, seed)
    finally:
        env.close()
    return {"observation": "state", "fixation": fixation_m, "env_steps": steps, "wall_s": wall,
            "seed": seed, "batch_size": batch_size, "train_mean_reward_per_5000_steps": curve,
            "eval_mean_reward": float(np.mean(evals)), "eval_success_rate": float(np.mean(np.array(evals) >= 500))}
