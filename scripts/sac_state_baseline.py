#!/usr/bin/env python3
"""SAC on the full state: the reference that shows what observing only z costs the learner.

Trains stable-baselines3's SAC with the same settings as scripts/train_sac.py (Appendix F:
alpha 0.2, tau 0.005, gamma 0.99, lr 3e-4, 256-256 ReLU; --batch-size) on the project's
Gymnasium env with observation = the true state (h, h', theta, theta'), instead of the z
history, for --steps env steps; then evaluates the deterministic policy on --eval-episodes
episodes from a seed it never trained on. Nothing ships: the log goes to OUT/episodes.csv and
the last stdout line is a JSON object with the training curve (mean reward per 5,000 steps)
and the evaluation. Compare with the z-history curves of cartpole_control/policies/*.png.

Example:
  python scripts/sac_state_baseline.py --fixation 1.0 --steps 20000
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cartpole_control.sac_networks import APPENDIX_F, NET_ARCH  # noqa: E402
from cartpole_sim.env import CartpoleEnv  # noqa: E402


class Log(BaseCallback):
    def __init__(self, path: str, total: int) -> None:
        super().__init__()
        self.rows, self.path, self.t0 = [], path, time.monotonic()
        self.bar = tqdm(total=total, unit="step", desc="sac(state)")

    def _on_step(self) -> bool:
        self.bar.update(1)
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self.rows.append((len(self.rows) + 1, self.num_timesteps, info["steps"], time.monotonic() - self.t0))
                self.bar.set_postfix(recent=f"{np.mean([r[2] for r in self.rows[-20:]]):.0f}")
        return True

    def _on_training_end(self) -> None:
        self.bar.close()
        with open(self.path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["episode", "env_steps", "reward", "wall_s"])
            w.writerows(self.rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixation", type=float, default=1.0, help="l0 (only the episode's geometry: the state is seen whole)")
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--eval-episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=os.path.join(ROOT, "data", "sac_state"))
    a = ap.parse_args(argv)
    if a.steps < 1000 or a.eval_episodes < 1:
        ap.error("--steps >= 1000 and --eval-episodes >= 1")
    torch.set_num_threads(1)
    os.makedirs(a.out, exist_ok=True)
    env = CartpoleEnv("state", a.fixation)
    env.reset(seed=a.seed)
    model = SAC("MlpPolicy", env, buffer_size=a.steps, batch_size=a.batch_size, ent_coef=0.2, learning_starts=1000,
                policy_kwargs={"net_arch": list(NET_ARCH)}, seed=a.seed, device="cpu", **APPENDIX_F)
    log = Log(os.path.join(a.out, "episodes.csv"), a.steps)
    t0 = time.monotonic()
    model.learn(a.steps, callback=log)
    wall = time.monotonic() - t0
    steps = np.array([r[1] for r in log.rows])
    rewards = np.array([r[2] for r in log.rows], float)
    curve = {str(b): float(rewards[(steps > b) & (steps <= b + 5000)].mean())
             for b in range(0, a.steps, 5000) if np.any((steps > b) & (steps <= b + 5000))}
    env.sim.seed(a.seed + 10_000)
    evals = []
    for _ in range(a.eval_episodes):
        obs, _ = env.reset()
        done, total = False, 0
        while not done:
            obs, r, term, trunc, _ = env.step(model.predict(obs, deterministic=True)[0])
            total, done = total + int(r), term or trunc
        evals.append(total)
    env.close()
    print(json.dumps({"observation": "state", "fixation": a.fixation, "env_steps": a.steps, "wall_s": wall,
                      "seed": a.seed, "batch_size": a.batch_size, "train_mean_reward_per_5000_steps": curve,
                      "eval_mean_reward": float(np.mean(evals)), "eval_success_rate": float(np.mean(np.array(evals) >= 500))}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
