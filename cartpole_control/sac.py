"""The SAC controller at run time: a trained stable-baselines3 policy on the z history.

``SacController.load(path)`` checks that the policy fits (observation: the H-value z history,
alone or as the "z" entry of the training env's Dict; one action) and fails with a clear
message otherwise; ``act(z)`` appends z, runs the actor deterministically (the mean action) and
returns the force [N]; ``reset()`` clears the history. Only the actor runs: the critics of a
shipped policy read the sim's state (sac_networks.py), which a deployed controller never has.
"""
from __future__ import annotations

import os

import numpy as np

from .z_history import HISTORY, ZHistory

POLICY_DIR = os.path.join(os.path.dirname(__file__), "policies")


def policy_path(sensor: str, fixation_m: float) -> str:
    return os.path.join(POLICY_DIR, f"sac_{sensor}_l0_{fixation_m:.2f}.zip")


def history_length(observation_space) -> int | None:
    """H of a policy's z history: a Box (H,) or a Dict with "z" (H,); None if neither."""
    from gymnasium import spaces

    if isinstance(observation_space, spaces.Dict):
        observation_space = observation_space.spaces.get("z")
    if isinstance(observation_space, spaces.Box) and len(observation_space.shape) == 1:
        return int(observation_space.shape[0])
    return None


class SacController:
    def __init__(self, model, force_limit_n: float = 10.0) -> None:
        import torch  # here, not at module level: the sweep driver imports policy_path only
        from gymnasium import spaces

        h, act = history_length(model.observation_space), model.action_space.shape
        if h is None or act != (1,):
            raise ValueError(f"policy observes {model.observation_space} and acts {act}; "
                             "expected a (H,) z history and one action")
        self.model, self.torch = model, torch
        self.dict_obs = isinstance(model.observation_space, spaces.Dict)  # the training env's {"z", "state"}
        self.history = ZHistory(h)
        self.limit = float(force_limit_n)

    @classmethod
    def load(cls, path: str, force_limit_n: float = 10.0, history: int = HISTORY) -> "SacController":
        if not os.path.exists(path):
            raise FileNotFoundError(f"no SAC policy at {path}. Train it with: python scripts/train_sac.py ...")
        from stable_baselines3 import SAC

        try:
            model = SAC.load(path, device="cpu")
        except Exception as e:  # a corrupt or foreign file
            raise ValueError(f"{path} is not a stable-baselines3 SAC policy: {e}") from e
        h = history_length(model.observation_space)
        if h != history:
            raise ValueError(f"{path} observes {model.observation_space}, not the ({history},) z history")
        return cls(model, force_limit_n)

    def reset(self) -> None:
        self.history.clear()

    def act(self, z_m: float) -> float:
        z = self.torch.as_tensor(self.history.push(z_m)[None].copy())
        with self.torch.no_grad():
            a = self.model.actor({"z": z} if self.dict_obs else z, deterministic=True)
        return float(np.clip(self.limit * float(a.reshape(-1)[0]), -self.limit, self.limit))
