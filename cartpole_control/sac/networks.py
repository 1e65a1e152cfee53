"""The SAC networks: an actor on the z history, critics on the sim's state (training only).

Actor (what the controller node runs): the z history through the fixed difference basis of
z_features.py, then 256-256 ReLU, Appendix F. Critics (two, and their targets): the true state
(h, h', theta, theta') through 256-256 ReLU. The critics exist only while training in
simulation, where the state is known; a deployed policy never reads it. This is the asymmetric
actor-critic of Pinto et al. (RSS 2018, "Asymmetric Actor Critic for Image-Based Robot
Learning"); Appendix F's critics read the z history instead. Measured on the l0 = 1.0 true-z
cell (README, SAC): with z-history critics SAC stayed at or below the zero-force level, with
state critics it balances.

The training env's observation is a Dict {"z": (H,), "state": (4,)} (z_history_env.WithState);
at run time the actor is called on {"z": history} alone (sac.SacController).
"""
from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import MultiInputPolicy

from cartpole_control.sac.z_features import DifferenceFeatures

NET_ARCH = [256, 256]  # actor and critics, ReLU (Appendix F)
APPENDIX_F = {"learning_rate": 3e-4, "tau": 0.005, "gamma": 0.99}  # Adam is SB3's default
ALPHA = {"true": 0.2, "depth": 0.2, "rgb": 0.01}  # entropy temperature per sensor (Appendix F)


class StateFeatures(BaseFeaturesExtractor):
    """The critics' input: the "state" entry of the training env's Dict observation."""

    def __init__(self, observation_space: gym.spaces.Dict) -> None:
        super().__init__(observation_space, int(observation_space["state"].shape[0]))

    def forward(self, observations) -> torch.Tensor:
        return observations["state"].float()


class AsymmetricSacPolicy(MultiInputPolicy):
    """SB3's SAC policy with the actor on DifferenceFeatures (features_extractor_kwargs:
    scales) and the critics on StateFeatures."""

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        kwargs = self._update_features_extractor(self.critic_kwargs, StateFeatures(self.observation_space))
        return ContinuousCritic(**kwargs).to(self.device)


def policy_kwargs(scales: list[float], window: int = 0) -> dict:
    """The networks of every shipped policy (the module docstring); `scales` from
    z_features.feature_scales on the cell's histories: ORDER + 1 of them for the difference
    basis, or one (order 0: the raw history, divided by its spread) for the ablation; `window`
    the basis's smoothing window (z_features.difference_basis; 0: stride-1 differences)."""
    return {"net_arch": list(NET_ARCH), "features_extractor_class": DifferenceFeatures,
            "features_extractor_kwargs": {"scales": [float(s) for s in scales], "order": len(scales) - 1,
                                          "window": int(window)}}



def make_sac(env: gym.Env, sensor: str, scales: list[float], seed: int, batch_size: int = 64,
             buffer_size: int = 1_000_000, learning_starts: int = 1000, critic: str = "state", window: int = 0):
    """A new stable-baselines3 SAC with the shipped networks and Appendix F's settings on the
    training env (z_history_env.WithState). critic="z": the ablation with Appendix F's critics,
    which read the z history through the actor's input layer instead of the state. window: the
    actor's input basis (policy_kwargs)."""
    from stable_baselines3 import SAC

    if critic not in ("state", "z"):
        raise ValueError(f"critic must be 'state' or 'z', got {critic!r}")
    policy = AsymmetricSacPolicy if critic == "state" else MultiInputPolicy
    return SAC(policy, env, buffer_size=buffer_size, batch_size=batch_size, ent_coef=ALPHA[sensor],
               learning_starts=learning_starts, policy_kwargs=policy_kwargs(scales, window), seed=seed, device="cpu",
               **APPENDIX_F)
