"""Gymnasium env over the project's physics, camera and episode rules.

Observations (``obs``): ``state`` (h, h', theta, theta'), ``z`` (the true fixation depth [m]),
``depth`` (120 x 100 float32 metres, +inf = no return) or ``rgb`` (120 x 100 x 3 uint8).
Action: the force on the cart, Box([-10], [10]) N. Reward 1 for every step that ends inside
the limits; ``terminated`` on |h| > 0.6 m or |theta| > 15 deg, ``truncated`` at 500 steps.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cartpole_sim.plant.camera import CameraConfig
from cartpole_sim.plant.episode import MAX_STEPS, EpisodeRules
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.simulation import Simulation

OBSERVATIONS = ("state", "z", "depth", "rgb")


class CartpoleEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, obs: str = "state", fixation_m: float = 1.0, pole_model: str = "point_mass",
                 camera: CameraConfig = CameraConfig(), rules: EpisodeRules = EpisodeRules(),
                 render_mode: str | None = None) -> None:
        if obs not in OBSERVATIONS:
            raise ValueError(f"obs must be one of {OBSERVATIONS}, got {obs!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.obs_type, self.render_mode = obs, render_mode
        render = {"depth": ("depth",), "rgb": ("rgb",)}.get(obs, ())
        if render_mode == "rgb_array":
            render = tuple(set(render) | {"rgb"})
        self.sim = Simulation(CartpoleParams(pole_model=pole_model), fixation_m, camera, rules,
                              render=render)
        limit = self.sim.params.force_limit_n
        self.action_space = spaces.Box(-limit, limit, shape=(1,), dtype=np.float32)
        h, w = camera.height, camera.width
        self.observation_space = {
            "state": spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64),
            "z": spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float64),
            "depth": spaces.Box(0.0, np.inf, shape=(h, w), dtype=np.float32),
            "rgb": spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8),
        }[obs]
        self._frame = None

    def _observation(self):
        self._frame = frame = self.sim.observe()
        if self.obs_type == "state":
            return frame.state.astype(np.float64)
        if self.obs_type == "z":
            return np.array([frame.z_m])
        return frame.depth if self.obs_type == "depth" else frame.rgb

    def _info(self) -> dict:
        return {"state": self.sim.state.copy(), "z": self._frame.z_m, "steps": self.sim.steps}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.sim.seed(seed)
        state = None if options is None else options.get("state")
        self.sim.start_episode(state)
        obs = self._observation()
        return obs, self._info()

    def step(self, action):
        before = self.sim.steps
        reason = self.sim.step(float(np.asarray(action, dtype=np.float64).reshape(-1)[0]))
        reward = float(self.sim.steps - before)
        obs = self._observation()
        terminated = reason is not None and reason != MAX_STEPS
        truncated = reason == MAX_STEPS
        info = self._info()
        if reason is not None:
            info["end_reason"] = reason
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self._frame.rgb if self._frame is not None else self.sim.observe().rgb
        return None

    def close(self) -> None:
        self.sim.close()
