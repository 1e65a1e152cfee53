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

Noisy perception: stride-1 differences amplify estimation error (the order-j difference of
white noise of std s has std s * sqrt(C(2j, j)): 1.4 s, 2.4 s, 4.5 s). On the RGB CNN's
estimates (3-8 mm RMS) the order-2 and order-3 features of the cell's histories are almost
all noise (their spread 11-20 mm against 0.2-0.4 mm on true z at l0 = 1.0), so the only
well-conditioned inputs carry no velocity or acceleration. With ``window`` W > ORDER the
newest rows instead hold the derivatives [m / step^j] at the newest sample of the degree-ORDER
least-squares polynomial through the newest W samples (a causal Savitzky-Golay
differentiator, Savitzky & Golay 1964), which averages the noise over W samples; the map
stays invertible (tested). window = 0 (every policy shipped before it) is the stride-1 basis.
"""
from __future__ import annotations

from math import comb, factorial

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

ORDER = 3  # differences of order 0..3: the state at l0 = 1.0


def polynomial_derivatives(window: int, order: int = ORDER) -> np.ndarray:
    """D ((order + 1) x window): D @ z_window = the value and derivatives 0..order [m / step^j]
    at the newest sample of the degree-`order` least-squares polynomial through the window's
    samples (oldest first, newest last): row j is j! times the j-th coefficient's
    least-squares weights on sample times -(window-1) .. 0 [steps]."""
    if window <= order:
        raise ValueError(f"a window must hold more than order = {order} samples, got {window}")
    t = np.arange(-(window - 1), 1, dtype=np.float64)
    weights = np.linalg.pinv(np.vander(t, order + 1, increasing=True))
    return weights * np.array([float(factorial(j)) for j in range(order + 1)])[:, None]


def difference_basis(history: int, order: int = ORDER, window: int = 0) -> np.ndarray:
    """T (history x history) with T @ z = the features before scaling (z newest last); the
    rows other than H-1-j (j = 0..order) are the identity. window = 0: row H-1-j is the
    order-j backward difference at the newest sample; window = W > order: row H-1-j is the
    j-th derivative of the least-squares polynomial through the newest W samples
    (`polynomial_derivatives`)."""
    if not 0 <= order < history:
        raise ValueError(f"order must be in [0, {history - 1}], got {order}")
    if window and not order < window <= history:
        raise ValueError(f"window must be 0 or in [{order + 1}, {history}], got {window}")
    t = np.eye(history)
    if window:
        t[history - 1 - np.arange(order + 1)] = 0.0
        t[history - 1 - np.arange(order + 1), history - window:] = polynomial_derivatives(window, order)
        return t
    for j in range(order + 1):
        row = np.zeros(history)
        for i in range(j + 1):
            row[history - 1 - i] = (-1) ** i * comb(j, i)
        t[history - 1 - j] = row
    return t


def feature_scales(histories: np.ndarray, order: int = ORDER, window: int = 0) -> list[float]:
    """[scale_0, ..., scale_order]: the standard deviation of each difference feature (of
    `difference_basis(H, order, window)`) over `histories` (N x H, z [m]); raises if a scale
    is zero (no motion seen)."""
    histories = np.asarray(histories, np.float64)
    if histories.ndim != 2 or len(histories) < 2:
        raise ValueError(f"histories must be N x H with N >= 2, got shape {histories.shape}")
    f = histories @ difference_basis(histories.shape[1], order, window).T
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
    sac/networks.py, which this layer never reads). No trainable parameters; `scales` (and `window`) as from
    `feature_scales`, saved with the policy."""

    def __init__(self, observation_space: gym.Space, scales: list[float], order: int = ORDER,
                 window: int = 0) -> None:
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
        m = difference_basis(h, order, window) / per_row[:, None]
        self.register_buffer("matrix", torch.as_tensor(m.T, dtype=torch.float32))

    def forward(self, observations) -> torch.Tensor:
        z = observations[self.key] if self.key else observations
        features = z.float() @ self.matrix
        if self.with_forces:
            features = torch.cat([features, observations["u"].float()], dim=-1)
        return features
