"""Perception CNN and datasets (issue 3, in progress): shapes, storage, a tiny training run."""
import numpy as np
import pytest
import torch

from cartpole_perception.cnn import FixationCNN, preprocess
from cartpole_perception.dataset import decode_depth, encode_depth, generate, load
from cartpole_perception.train import TrainConfig, train


@pytest.mark.parametrize("modality,shape", [("depth", (4, 120, 100)), ("rgb", (4, 120, 100, 3))])
def test_cnn_shapes_for_both_modalities(modality, shape):
    images = np.random.default_rng(0).uniform(1, 4, shape)
    if modality == "rgb":
        images = (images * 60).astype(np.uint8)
    x = preprocess(images.astype(np.float32) if modality == "depth" else images, modality)
    assert x.shape == (4, 1 if modality == "depth" else 3, 120, 100)
    net = FixationCNN(modality)
    assert net.features(x).shape == (4, 1024)  # the 1024 inputs of Appendix G's linear layer
    assert net(x).shape == (4,)


def test_depth_storage_round_trip():
    d = np.array([[2.5, np.inf], [1.23456, 6.0]], np.float32)
    back = decode_depth(encode_depth(d))
    assert np.isposinf(back[0, 1]) and np.allclose(back[np.isfinite(back)], d[np.isfinite(d)], atol=1e-4)


def test_dataset_is_seeded_labelled_and_resumable(tmp_path):
    a = tmp_path / "a"
    generate(str(a), 0.8, "depth", 30, seed=1, shard_size=10, progress=False)
    images, z, settings = load(str(a))
    assert images.shape == (30, 120, 100) and z.shape == (30,) and settings["n"] == 30
    assert np.abs(z).max() <= 0.6 + 0.8 * np.sin(np.radians(15)) + 1e-6
    # an interrupted run that resumes gives the same data
    b = tmp_path / "b"
    generate(str(b), 0.8, "depth", 30, seed=1, shard_size=10, progress=False)
    (b / "shard_0002.npz").unlink()
    generate(str(b), 0.8, "depth", 30, seed=1, shard_size=10, progress=False)
    images_b, z_b, _ = load(str(b))
    assert np.array_equal(z, z_b) and np.array_equal(images, images_b)
    with pytest.raises(ValueError, match="other settings"):
        generate(str(a), 0.7, "depth", 30, seed=1, shard_size=10, progress=False)


def test_training_on_a_tiny_set_lowers_the_loss(tmp_path):
    data = tmp_path / "data"
    generate(str(data), 1.0, "depth", 40, seed=0, shard_size=40, progress=False)
    cfg = TrainConfig(epochs=20, batch_size=8, lr=1e-3, val_fraction=0.2, test_fraction=0.2, patience=20)
    out = tmp_path / "model" / "depth.pt"
    meta = train(str(data), str(out), cfg, progress=False)
    curve = meta["curve"]
    assert curve[-1]["train_mse"] < 0.5 * curve[0]["train_mse"]
    assert meta["best_val_mse"] < curve[0]["val_mse"]
    assert out.exists() and out.with_suffix(".png").exists() and out.with_suffix(".json").exists()
    assert meta["dataset_size"] == 40 and meta["test_rmse_mm"] > 0 and meta["test_nrmse_percent"] > 0
    net = FixationCNN("depth")
    net.load_state_dict(torch.load(out)["state_dict"])  # the saved checkpoint loads back
