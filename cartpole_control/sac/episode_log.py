"""The episode log of a SAC run: one CSV row per finished training episode.

Columns ``episode`` (1, 2, ...), ``env_steps`` (the run's env steps when the episode ended),
``reward`` (steps survived, at most 500) and ``wall_s`` (the run's wall time [s] at that
moment, resumed runs included). sac/training.py appends to it as a run goes and truncates it
on resume; its copy ships beside each policy as ``<policy>_episodes.csv``; sac_report.py and
sac/state_baseline.py read it.
"""
from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Sequence

import numpy as np

FIELDS = ("episode", "env_steps", "reward", "wall_s")
WINDOW = 20  # episodes in the running mean of the learning curves (and in the early-stopping trigger)


def read_rows(path: str) -> list[dict[str, str]]:
    """The log's rows as read (strings), in order; [] for a log with the header only."""
    with open(path) as f:
        return list(csv.DictReader(f))


def read_log(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(env steps at each episode's end, the episode rewards [steps survived])."""
    rows = read_rows(path)
    return (np.array([int(r["env_steps"]) for r in rows], dtype=np.int64),
            np.array([float(r["reward"]) for r in rows], dtype=float))


def write_log(path: str, rows: Iterable[Sequence | dict]) -> None:
    """Write a whole log: the header, then `rows` (sequences in FIELDS order, or dicts)."""
    rows = list(rows)
    with open(path, "w", newline="") as f:
        if rows and isinstance(rows[0], dict):
            w = csv.DictWriter(f, fieldnames=list(FIELDS))
            w.writeheader()
            w.writerows(rows)
        else:
            w = csv.writer(f)
            w.writerow(FIELDS)
            w.writerows(rows)


def append_episode(path: str, episode: int, env_steps: int, reward: float, wall_s: float) -> None:
    """Append one episode (the header first if the log does not exist yet); wall_s to 0.1 s."""
    new = not os.path.exists(path)
    with open(path, "a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(FIELDS)
        w.writerow([episode, env_steps, reward, f"{wall_s:.1f}"])


def truncate_log(path: str, env_steps: int) -> list[float]:
    """Drop the episodes that ended after `env_steps` (those a killed run logged after its last
    checkpoint: the resumed model never saw them) and return the rewards of those kept. The file
    is rewritten only if something is dropped; a missing log keeps nothing."""
    if not os.path.exists(path):
        return []
    rows = read_rows(path)
    kept = [r for r in rows if int(r["env_steps"]) <= env_steps]
    if len(kept) < len(rows):
        write_log(path, kept)
    return [float(r["reward"]) for r in kept]


def running_mean(rewards: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Mean of each `window` consecutive rewards (len - window + 1 of them); the rewards as they
    are when there are fewer than `window`."""
    rewards = np.asarray(rewards, dtype=float)
    if len(rewards) < window:
        return rewards
    return np.convolve(rewards, np.ones(window) / window, mode="valid")


def block_means(steps: np.ndarray, rewards: np.ndarray, upto: int, block: int = 5000,
                digits: int | None = 1) -> list[float]:
    """Mean reward of the episodes ending in each `block`-step block (b, b + block] for b = 0,
    block, ... below `upto` env steps; nan for a block in which no episode ended. Rounded to
    `digits` decimals (None: unrounded)."""
    steps, rewards = np.asarray(steps), np.asarray(rewards, dtype=float)
    out = []
    for b in range(0, upto, block):
        m = (steps > b) & (steps <= b + block)
        if not m.any():
            out.append(float("nan"))
            continue
        mean = float(rewards[m].mean())
        out.append(round(mean, digits) if digits is not None else mean)
    return out
