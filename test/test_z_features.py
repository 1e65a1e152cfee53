"""The actor's input layer: an invertible difference basis of the z history, standardized
(stride-1 differences, or least-squares derivatives over a window for noisy perception)."""
import gymnasium as gym
import numpy as np
import pytest
import torch

from cartpole_control.sac.z_features import DifferenceFeatures, difference_basis, feature_scales, polynomial_derivatives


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


def test_windowed_basis_gives_a_cubic_s_derivatives_at_the_newest_sample_and_is_invertible():
    h, w = 60, 32
    t = np.arange(h, dtype=float) - (h - 1)  # newest sample at t = 0 [steps]
    z = 0.3 + 0.02 * t - 0.001 * t ** 2 + 2e-5 * t ** 3
    f = difference_basis(h, 3, w) @ z
    assert f[[h - 1, h - 2, h - 3, h - 4]] == pytest.approx([0.3, 0.02, -0.002, 6 * 2e-5], rel=1e-6)
    assert np.array_equal(f[: h - 4], z[: h - 4])  # the older samples pass through
    assert np.all(difference_basis(h, 3, w)[h - 4:, : h - w] == 0)  # only the newest w samples enter
    for window in (4, 8, 32, 100):
        assert np.linalg.matrix_rank(difference_basis(200, 3, window)) == 200
    for bad in (2, 3, 61):
        with pytest.raises(ValueError, match="window"):
            difference_basis(h, 3, bad)
    with pytest.raises(ValueError, match="more than order"):
        polynomial_derivatives(3, 3)


def test_the_window_averages_white_noise_out_of_the_velocity_feature():
    """White noise of std s: the stride-1 first difference has std sqrt(2) s; the slope of a
    cubic fit over 32 samples at its newest end far less (its weights' norm)."""
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 1e-3, (4000, 64))
    stride1, window = feature_scales(noise), feature_scales(noise, window=32)
    assert stride1[1] == pytest.approx(np.sqrt(2) * 1e-3, rel=0.05)
    expected = 1e-3 * np.linalg.norm(polynomial_derivatives(32)[1])
    assert window[1] == pytest.approx(expected, rel=0.05) and window[1] < stride1[1] / 4
    assert window[3] < stride1[3] / 100


def test_extractor_with_a_window_divides_the_windowed_basis_by_the_scales():
    box = gym.spaces.Box(-np.inf, np.inf, (40,), np.float32)
    scales = [2.0, 0.5, 0.25, 0.125]
    fx = DifferenceFeatures(gym.spaces.Dict({"z": box, "u": gym.spaces.Box(-1, 1, (2,))}), scales, window=16)
    z = np.random.default_rng(2).normal(size=(1, 40))
    per_row = np.full(40, 2.0)
    per_row[[39, 38, 37, 36]] = scales
    out = fx({"z": torch.tensor(z, dtype=torch.float32), "u": torch.tensor([[0.5, -1.0]])})
    expected = np.concatenate([(difference_basis(40, 3, 16) @ z[0]) / per_row, [0.5, -1.0]])
    assert np.allclose(out.numpy()[0], expected, atol=1e-5)
