"""The actor's input layer: an invertible difference basis of the z history, standardized."""
import gymnasium as gym
import numpy as np
import pytest
import torch

from cartpole_control.z_features import DifferenceFeatures, difference_basis, feature_scales


def test_basis_gives_the_newest_backward_differences_and_is_invertible():
    h = 8
    z = np.arange(h, dtype=float) ** 3  # z_i = i^3: differences at i = 7 are 343, 127, 36, 6
    f = difference_basis(h) @ z
    assert f[h - 1] == 343 and f[h - 2] == 343 - 216 and f[h - 3] == 343 - 2 * 216 + 125
    assert f[h - 4] == 343 - 3 * 216 + 3 * 125 - 64 == 6  # third difference of a cubic: 3! = 6
    assert np.array_equal(f[: h - 4], z[: h - 4])  # the older samples pass through
    assert np.linalg.matrix_rank(difference_basis(200)) == 200
    with pytest.raises(ValueError):
        difference_basis(3, order=3)


def test_scales_are_the_feature_spreads_and_a_still_history_is_refused():
    rng = np.random.default_rng(0)
    hist = np.cumsum(rng.normal(0, 1e-3, (500, 20)), axis=1)  # random walks: diff std 1e-3
    s = feature_scales(hist)
    assert s[1] == pytest.approx(1e-3, rel=0.1)
    assert s[2] == pytest.approx(np.sqrt(2) * 1e-3, rel=0.1)  # white steps: var of Δ² is 2 σ²
    with pytest.raises(ValueError, match="never varies"):
        feature_scales(np.ones((10, 20)))


def test_extractor_reads_only_z_of_a_dict_and_divides_by_the_scales():
    box = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
    scales = [2.0, 0.5, 0.25, 0.125]
    fx = DifferenceFeatures(gym.spaces.Dict({"z": box, "state": gym.spaces.Box(-1, 1, (4,))}), scales)
    z = torch.tensor([[0.0, 0.0, 1.0, 2.0, 4.0, 8.0]])
    out = fx({"z": z, "state": torch.full((1, 4), 1e6)})
    assert torch.allclose(out, fx({"z": z}))
    expected = torch.tensor([[0.0 / 2, 0.0 / 2, (8 - 3 * 4 + 3 * 2 - 1) / 0.125, (8 - 8 + 2) / 0.25,
                              (8 - 4) / 0.5, 8 / 2.0]])
    assert torch.allclose(out, expected)
    assert sum(p.numel() for p in fx.parameters()) == 0  # fixed: nothing to train
