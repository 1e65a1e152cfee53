"""Gymnasium env for SAC: observation = the last 200 perceived z (and optionally the last K
forces), action = force.

Observation: with forces=0 (Appendix F) a Box (H,) of the newest H estimates, newest last;
with forces=K > 0 a Dict {"z": (H,), "u": (K,)}, "u" the last K actions a in [-1, 1] (force /
limit) that led to this frame, zeros at an episode's start (z_history.ForceHistory). The env runs the project's Simulation (physics, camera, episode rules) and the same
FixationEstimator as the perception node (true z, or the shipped depth / RGB CNN on rendered
images), so what is trained is what the graph deploys. Action: a in [-1, 1], force = 10 a N
(SB3's SAC squashes to [-1, 1]); reward 1 per step survived (a failing step earns 0);
terminated at |h| > 0.6 m or |theta| > 15 deg, truncated at 500 steps.

With ``delay`` d > 0 the pipeline answers d periods late, as the controller node's ``delay``
parameter makes it (evaluation/delay.py): the observation after frame k holds the estimates up
to frame k - d. An episode starts with d steps of 0 N (nothing has been measured yet; they earn
no reward, though the sim counts them, as the graph does), so the policy's first action is the
one the deployed DelayedController asks of it at frame d.
"""
from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cartpole_perception.estimator import FixationEstimator
from cartpole_sim.plant.episode import MAX_STEPS
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.simulation import Simulation

from cartpole_control.sac.z_history import HISTORY, ForceHistory, ZHistory


class ZHistoryEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, sensor: str = "true", fixation_m: float = 1.0, history: int = HISTORY,
                 params: CartpoleParams = CartpoleParams(), estimator: FixationEstimator | None = None,
                 forces: int = 0, delay: int = 0) -> None:
        if forces < 0:
            raise ValueError(f"forces must be >= 0, got {forces}")
        if isinstance(delay, bool) or int(delay) != delay or delay < 0:
            raise ValueError(f"delay must be a whole number of periods >= 0, got {delay!r}")
        self.delay = int(delay)
        self.pending: deque = deque()  # estimates not yet delivered (the newest delay of them)
        self.sim = Simulation(params, fixation_m, render=() if sensor == "true" else (sensor,))
        self.estimator = estimator or FixationEstimator(sensor, fixation_m)
        self.history = ZHistory(history)
        self.forces = ForceHistory(forces) if forces else None
        self.force_scale_n = params.force_limit_n
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        z_space = spaces.Box(-np.inf, np.inf, shape=(history,), dtype=np.float32)
        self.observation_space = z_space if not forces else spaces.Dict(
            {"z": z_space, "u": spaces.Box(-1.0, 1.0, shape=(forces,), dtype=np.float32)})

    def _measure(self):
        """The estimate delivered now: the one of `delay` frames ago (None before frame delay)."""
        self.pending.append(self.estimator.from_frame(self.sim.observe()))
        return self.pending.popleft() if len(self.pending) > self.delay else None

    def _observe(self, z_m: float):
        z = self.history.push(z_m).copy()
        return z if self.forces is None else {"z": z, "u": self.forces.buf.copy()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.sim.seed(seed)
        self.history.clear()
        if self.forces is not None:
            self.forces.clear()
        state = None if options is None else options.get("state")
        while True:
            self.pending.clear()
            self.sim.start_episode(state)
            z = self._measure()
            ended = None
            while z is None and ended is None:  # the first `delay` frames: 0 N (module docstring)
                ended = self.sim.step(0.0)
                z = self._measure()
            if ended is None:
                return self._observe(z), {}
            state = None  # fell before the first measurement arrived: draw another start

    def step(self, action):
        a = float(np.clip(np.asarray(action, np.float64).reshape(-1)[0], -1.0, 1.0))
        before = self.sim.steps
        reason = self.sim.step(self.force_scale_n * a)
        if self.forces is not None:
            self.forces.push(a)
        obs = self._observe(self._measure())
        info = {"steps": self.sim.steps}
        if reason is not None:
            info["end_reason"] = reason
        return obs, float(self.sim.steps - before), reason is not None and reason != MAX_STEPS, \
            reason == MAX_STEPS, info

    def close(self) -> None:
        self.sim.close()


def newest_z(observation) -> float:
    """The newest estimate [m] of a ZHistoryEnv observation (a Box or the Dict with "z")."""
    z = observation["z"] if isinstance(observation, dict) else observation
    return float(z[-1])


class WithState(gym.ObservationWrapper):
    """The training env for SAC's critics (sac/networks.py): observation {"z": the history,
    ["u": the last forces,] "state": the sim's true (h, h', theta, theta')}. The state is
    simulation-only knowledge; the actor reads "z" (and "u") alone."""

    def __init__(self, env: ZHistoryEnv) -> None:
        super().__init__(env)
        inner = env.observation_space
        entries = dict(inner.spaces) if isinstance(inner, spaces.Dict) else {"z": inner}
        self.observation_space = spaces.Dict({
            **entries, "state": spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float32)})

    def observation(self, observation):
        entries = dict(observation) if isinstance(observation, dict) else {"z": observation}
        return {**entries, "state": self.unwrapped.sim.state.astype(np.float32)}


def random_force_histories(env: ZHistoryEnv, steps: int, seed: int) -> np.ndarray:
    """steps x H: the z histories of `steps` steps of uniform random forces in [-10, 10] N,
    episodes restarting as they end (the histories z_features.feature_scales is taken on)."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = np.empty((steps, env.history.buf.shape[0]), np.float32)
    for t in range(steps):
        out[t] = obs["z"] if isinstance(obs, dict) else obs
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1.0, 1.0, 1))
        if terminated or truncated:
            obs, _ = env.reset()
    return out


def env_episodes(env, controller, episodes: int, seed: int) -> list[int]:
    """Steps survived per episode through the Gymnasium env (ZHistoryEnv), the
    controller answering the newest z of each observation; the first reset seeds the env, as
    the sim node seeds its Simulation, so a seed gives the graph's initial states."""
    rewards = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed if ep == 0 else None)
        controller.reset()
        total, done = 0, False
        while not done:
            u = controller.act(newest_z(obs))
            obs, r, terminated, truncated, _ = env.step([u / env.force_scale_n])
            total, done = total + int(r), terminated or truncated
        rewards.append(total)
    return rewards
