"""The paper's model selection: the top checkpoints of a run by its running training reward.

The paper's code (jingxixu/rl-vs-control) saves its SAC agent every 10 episodes
(train_rl_sac.py, ``--save_interval 10``) with the running reward, the mean reward of the last
100 training episodes; evaluate_best_models.py then evaluates the 20 checkpoints with the
highest running reward (``--num_epoch 20``) on 100 episodes each. Our runs ship their last
policy instead; ``BestCheckpoints`` keeps what the paper's selection would choose from, so a
run can ship the best of them (training.py, ``--select-best K``).

Plain Python: the model is saved by the ``save`` callable it is handed, so the bookkeeping is
tested without stable-baselines3.
"""
from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence

import numpy as np

SAVE_EVERY = 10  # episodes between the paper's checkpoints (train_rl_sac.py --save_interval)
RUNNING = 100  # episodes in the paper's running reward (a deque of maxlen 100)
PAPER_TOP = 20  # checkpoints the paper's evaluate_best_models.py evaluates (--num_epoch)


def running_reward(rewards: Sequence[float]) -> float:
    """Mean reward of the last RUNNING episodes (of all, before there are that many), as the
    paper's training loop computes it."""
    return float(np.mean(rewards[-RUNNING:]))


class BestCheckpoints:
    """The `keep` checkpoints with the highest running reward, in `directory`.

    ``offer(rewards, env_steps, save)`` after every episode: at every SAVE_EVERY-th episode,
    if the running reward is among the best `keep` so far, ``save(path)`` writes the model
    there and the worst kept one is deleted. index.json holds the kept entries (episode,
    env_steps, running_reward, path), so a resumed run goes on from them; entries of episodes
    after `resumed_episodes` (a run resumed from an earlier checkpoint) are dropped."""

    def __init__(self, directory: str, keep: int = PAPER_TOP, resumed_episodes: int | None = None) -> None:
        if keep < 1:
            raise ValueError(f"keep must be >= 1, got {keep}")
        self.directory, self.keep = directory, keep
        self.index_path = os.path.join(directory, "index.json")
        os.makedirs(directory, exist_ok=True)
        self.entries: list[dict] = []
        if os.path.exists(self.index_path):
            with open(self.index_path) as f:
                self.entries = json.load(f)
        if resumed_episodes is not None:
            for e in [e for e in self.entries if e["episode"] > resumed_episodes]:
                self._delete(e)
            self.entries = [e for e in self.entries if e["episode"] <= resumed_episodes]
        self._write()

    def offer(self, rewards: Sequence[float], env_steps: int, save: Callable[[str], None]) -> bool:
        """Keep the model at this episode if due and among the best; True if it was saved."""
        episode = len(rewards)
        if episode == 0 or episode % SAVE_EVERY:
            return False
        rr = running_reward(rewards)
        if len(self.entries) >= self.keep and rr <= min(e["running_reward"] for e in self.entries):
            return False
        path = os.path.join(self.directory, f"episode_{episode}.zip")
        save(path)
        self.entries.append({"episode": episode, "env_steps": int(env_steps), "running_reward": rr,
                             "path": os.path.basename(path)})
        if len(self.entries) > self.keep:
            worst = min(self.entries, key=lambda e: (e["running_reward"], -e["episode"]))
            self._delete(worst)
            self.entries.remove(worst)
        self._write()
        return True

    def candidates(self) -> list[dict]:
        """The kept entries, best running reward first, each with its absolute path."""
        ranked = sorted(self.entries, key=lambda e: (-e["running_reward"], e["episode"]))
        return [{**e, "path": os.path.join(self.directory, e["path"])} for e in ranked]

    def _delete(self, entry: dict) -> None:
        path = os.path.join(self.directory, entry["path"])
        if os.path.exists(path):
            os.unlink(path)

    def _write(self) -> None:
        tmp = self.index_path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(self.entries, f, indent=1)
        os.replace(tmp, self.index_path)
