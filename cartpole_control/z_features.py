"""The SAC networks' input layer: the z history in a backward-difference basis, standardized.

At l0 = 1.0 the state of our point-mass cartpole is (z, z', z'', z''') (relative degree 4), so
what a policy needs from the last H = 200 estimates is in their newest differences, which are
hundredths of a millimetre against a z of centimetres. Appendix F's networks take the raw
history; fed that way the actor's first layer must learn these cancellations from a 1e-4
signal, and SAC did not within 270,000 steps (README, SAC). This layer rewrites the same
history in another basis before the 256-256 MLP:

    feature[H-1-j] = (backward difference of order j of z at the newest sample) / scale_j,
                     j = 0..ORDER (stride 1: z_k, z_k - z_(k-1), z_k - 2 z_(k-1) + z_(k-2), ...)
    feature[i]     = z_i / scale_0 for the older samples.

The map is a fixed, invertible (triangular) linear map of the 200 inputs, so a first layer
W @ feature is exactly a first layer W' @ z: the networks can represent the same functions as
Appendix F's; only the conditioning the optimizer sees changes. The scales are the standard
deviations of the features on the cell's own histories (`feature_scales`, from rollouts of
random forces through the cell's perception), stored in the policy.
"""
from __future__ import annotations

from math import comb

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

ORDER = 3  # differences of order 0..3: the state at l0 = 1.0


def difference_basis(history: int, order: int = ORDER) -> np.ndarray:
    """T (history x history) with T @ z = the features before scaling; rows H-1-j hold the
    order-j backward difference at the newest sample (z newest last), the others identity."""
    if not 0 <= order < history:
        raise ValueError(f"order must be in [0, {history - 1}], got {order}")
    t = np.eye(history)
    for j in range(order + 1):
        row = np.zeros(history)
        for i in range(j + 1):
            row[history - 1 - i] = (-1) ** i * comb(j, i)
        t[history - 1 - j] = row
    return t


def feature_scales(histories: np.ndarray, order: int = ORDER) -> list[float]:
    """[scale_0, ..., scale_order]: the standard deviation of each difference feature over
    `histories` (N x H, z [m]); raises if a scale is zero (no motion seen)."""
    histories = np.asarray(histories, np.float64)
    if histories.ndim != 2 or len(histories) < 2:
        raise ValueError(f"histories must be N x H with N >= 2, got shape {histories.shape}")
    f = histories @ difference_basis(histories.shape[1], order).T
    h = histories.shape[1]
    scales = [float(f[:, h - 1 - j].std()) for j in range(order + 1)]
    if min(scales) <= 0.0:
        raise ValueError(f"a feature never varies in these histories (scales {scales})")
    return scales


class DifferenceFeatures(BaseFeaturesExtractor):
    """SB3 features extractor: z history (H,) -> the standardized difference features (H,),
    followed by the last K forces (K,) as they are (fractions of the limit, already in [-1, 1])
    where the observation has them.

    Takes a Box (H,) observation, or a Dict whose "z" entry is the history and whose optional
    "u" entry holds the forces (the training env also carries the sim's state for the critics,
    sac_networks.py, which this layer never reads). No trainable parameters; `scales` as from
    `feature_scales`, saved with the policy."""

    def __init__(self, observation_space: gym.Space, scales: list[float], order: int = ORDER) -> None:
        self.key = "z" if isinstance(observation_space, gym.spaces.Dict) else None
        box = observation_space[self.key] if self.key else observation_space
        self.with_forces = self.key is not None and "u" in observation_space.spaces
        h = int(box.shape[0])
        k = int(observation_space["u"].shape[0]) if self.with_forces else 0
        super().__init__(observation_space, h + k)
        if len(scales) != order + 1 or min(scales) <= 0:
            raise ValueError(f"need {order + 1} positive scales, got {scales}")
        per_row = np.full(h, float(scales[0]))
        for j, s in enumerate(scales):
            per_row[h - 1 - j] = s
        m = difference_basis(h, order) / per_row[:, None]
        self.register_buffer("matrix", torch.as_tensor(m.T, dtype=torch.float32))

    def forward(self, observations) -> torch.Tensor:
        z = observations[self.key] if self.key else observations
        features = z.float() @ self.matrix
        if self.with_forces:
            features = torch.cat([features, observations["u"].float()], dim=-1)
        return features
