"""The SAC controller at run time: a trained stable-baselines3 policy on the z history.

``SacController.load(path)`` checks that the policy fits (observation of H values, one action)
and fails with a clear message otherwise; ``act(z)`` appends z, runs the policy
deterministically (the mean action) and returns the force [N]; ``reset()`` clears the history.
"""
from __future__ import annotations

import os

import numpy as np

from .z_history import HISTORY, ZHistory

POLICY_DIR = os.path.join(os.path.dirname(__file__), "policies")
NET_ARCH = [256, 256]  # actor and critics, ReLU (Appendix F)


def policy_kwargs() -> dict:
    """The networks every shipped policy has: 256-256 ReLU MLPs on the raw z history for the
    actor and both critics (Appendix F)."""
    return {"net_arch": list(NET_ARCH)}


def policy_path(sensor: str, fixation_m: float) -> str:
    return os.path.join(POLICY_DIR, f"sac_{sensor}_l0_{fixation_m:.2f}.zip")


class SacController:
    def __init__(self, model, force_limit_n: float = 10.0) -> None:
        obs, act = model.observation_space.shape, model.action_space.shape
        if len(obs) != 1 or act != (1,):
            raise ValueError(f"policy observes {obs} and acts {act}; expected (H,) and (1,)")
        self.model = model
        self.history = ZHistory(obs[0])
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
        if model.observation_space.shape != (history,):
            raise ValueError(f"{path} observes {model.observation_space.shape}, not the ({history},) z history")
        return cls(model, force_limit_n)

    def reset(self) -> None:
        self.history.clear()

    def act(self, z_m: float) -> float:
        obs = self.history.push(z_m)
        a, _ = self.model.predict(obs, deterministic=True)
        return float(np.clip(self.limit * float(np.asarray(a).reshape(-1)[0]), -self.limit, self.limit))
