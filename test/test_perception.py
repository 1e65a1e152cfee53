"""Perception CNN and datasets: shapes, region of interest, storage, training and its resume."""
import math

import numpy as np
import pytest
import torch

from cartpole_perception.cnn import SPECS, FixationCNN, preprocess
from cartpole_perception.dataset import decode_depth, encode_depth, generate, load
from cartpole_perception.estimator import FixationEstimator, load_model
from cartpole_perception.train import TrainConfig, augment, checkpoint_path, lr_factor, train
from cartpole_sim.plant.camera import Camera, CameraConfig
from cartpole_sim.plant.physics import CartpoleWorld


def _images(modality, n=4):
    shape = (n, 120, 100) if modality == "depth" else (n, 120, 100, 3)
    images = np.random.default_rng(0).uniform(1, 4, shape)
    return images.astype(np.float32) if modality == "depth" else (images * 60).astype(np.uint8)


@pytest.mark.parametrize("modality", ["depth", "rgb"])
def test_paper_code_network_is_five_convolutions_to_256x2x2(modality):
    """The paper's code: 120x100 -> 59x49 -> 29x24 -> 14x11 -> 6x5 -> 2x2 with 32/64/128/256/256
    channels (3x3, stride 2, no padding), flatten 1024 -> 64 -> 1."""
    net = FixationCNN(modality, "paper_code")
    x = preprocess(_images(modality), modality, "paper_code")
    assert x.shape == (4, 1 if modality == "depth" else 3, 120, 100)
    sizes, y = [], x
    for layer in net.features:
        y = layer(y)
        if isinstance(layer, torch.nn.Conv2d):
            assert layer.kernel_size == (3, 3) and layer.stride == (2, 2) and layer.padding == (0, 0)
            sizes.append(tuple(y.shape[1:]))
    assert sizes == [(32, 59, 49), (64, 29, 24), (128, 14, 11), (256, 6, 5), (256, 2, 2)]
    assert net.features(x).shape == (4, 1024) and net(x).shape == (4,)
    assert [m.in_features for m in net.head if isinstance(m, torch.nn.Linear)] == [1024, 64]


@pytest.mark.parametrize("modality", ["depth", "rgb"])
def test_roi_network_is_appendix_g_on_the_pole_region(modality):
    """Appendix G's text (four convolutions, 1024 -> 64 -> 1) on rows 26-119, columns 34-65."""
    net = FixationCNN(modality, "roi")
    x = preprocess(_images(modality), modality, "roi")
    assert x.shape == (4, 1 if modality == "depth" else 3, 94, 32)
    assert sum(isinstance(m, torch.nn.Conv2d) for m in net.features) == 4
    assert net.features(x).shape == (4, 1024) and net(x).shape == (4,)


@pytest.mark.parametrize("l0", [1.0, 0.7, 0.3])
def test_every_pose_projects_inside_the_region_of_interest(l0):
    """The ROI network sees only rows 26-119 x columns 34-65: at the corners of the pose range
    (|h| = 0.6 m, |theta| = 15 deg) every depth return and every non-background RGB pixel lies
    inside it, at least one pixel from its edge (the image's bottom row aside)."""
    (r0, r1), (c0, c1) = SPECS["roi"].rows, SPECS["roi"].cols
    world, camera = CartpoleWorld(fixation_m=l0), Camera(CameraConfig())
    try:
        for h in (-0.6, 0.0, 0.6):
            for th in (-math.radians(15), 0.0, math.radians(15)):
                world.reset([h, 0.0, th, 0.0])
                rgb, depth = camera.render(world.client)
                for seen in (np.isfinite(depth), rgb.astype(int).sum(-1) < 765):
                    rows, cols = np.where(seen)
                    assert len(rows) > 0
                    assert rows.min() > r0 and rows.max() < r1, (h, th, rows.min(), rows.max())
                    assert cols.min() > c0 and cols.max() < c1 - 1, (h, th, cols.min(), cols.max())
    finally:
        world.close()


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
    cfg = TrainConfig(epochs=20, batch_size=8, lr=1e-3, val_fraction=0.2, test_fraction=0.2)
    out = tmp_path / "model" / "depth_l0_1.00.pt"
    meta = train(str(data), str(out), cfg, progress=False)
    curve = meta["curve"]
    assert curve[-1]["train_mse"] < 0.5 * curve[0]["train_mse"]
    assert meta["best_val_mse"] < curve[0]["val_mse"]
    assert out.exists() and out.with_suffix(".png").exists() and out.with_suffix(".json").exists()
    assert meta["dataset_size"] == 40 and meta["test_rmse_mm"] > 0 and meta["test_nrmse_percent"] > 0
    est = FixationEstimator("depth", 1.0, model_file=str(out))  # the saved model loads back and runs
    images, z, _ = load(str(data))
    assert abs(est.from_image(images[0]) - z[0]) < 0.5


def test_resume_after_an_interrupted_epoch_gives_the_uninterrupted_model(tmp_path):
    data = tmp_path / "data"
    generate(str(data), 0.9, "depth", 48, seed=3, shard_size=48, progress=False)
    cfg = TrainConfig(epochs=3, batch_size=8, lr=1e-3, schedule="onecycle", seed=3)
    whole = tmp_path / "whole" / "depth_l0_0.90.pt"
    train(str(data), str(whole), cfg, progress=False)

    class Killed(Exception):
        pass

    def die_mid_epoch_2(epoch, batch):
        if epoch == 1 and batch == 2:
            raise Killed

    cut = tmp_path / "cut" / "depth_l0_0.90.pt"
    with pytest.raises(Killed):
        train(str(data), str(cut), cfg, progress=False, on_batch=die_mid_epoch_2)
    assert not cut.exists() and torch.load(checkpoint_path(str(cut)), weights_only=False)["state"]["epoch"] == 1
    meta = train(str(data), str(cut), cfg, progress=False)  # resumes from the end of epoch 1
    assert meta["epochs_run"] == 3
    a, b = torch.load(whole)["state_dict"], torch.load(cut)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="another run"):
        train(str(data), str(cut), TrainConfig(epochs=4, batch_size=8, seed=3), progress=False)


def test_photometric_augmentation_changes_brightness_and_adds_noise_only():
    x = torch.rand((64, 3, 40, 30))
    assert augment(x, TrainConfig(), torch.Generator().manual_seed(0)) is x  # off by default
    gain_only = augment(x, TrainConfig(augment_gain=0.1), torch.Generator().manual_seed(0))
    ratio = (gain_only / x).flatten(1)
    assert torch.allclose(ratio, ratio[:, :1].expand_as(ratio), rtol=1e-5)  # one gain per image, no shift
    assert 0.9 <= ratio.min() and ratio.max() <= 1.1 and ratio[:, 0].std() > 0.03
    cfg = TrainConfig(augment_noise=0.02)
    noisy = augment(x, cfg, torch.Generator().manual_seed(1))
    assert (noisy - x).std().item() == pytest.approx(0.02, rel=0.05)
    assert torch.equal(noisy, augment(x, cfg, torch.Generator().manual_seed(1)))  # seeded: resumes alike
    with pytest.raises(ValueError, match="augment"):
        TrainConfig(augment_gain=1.0)


def test_learning_rate_schedules():
    cos = TrainConfig(epochs=1, lr=1e-3, schedule="cosine", final_lr_fraction=0.01)
    assert lr_factor(0, 100, cos) == pytest.approx(1.0) and lr_factor(100, 100, cos) == pytest.approx(0.01)
    one = TrainConfig(epochs=1, schedule="onecycle", warmup_fraction=0.1, final_lr_fraction=0.01)
    assert lr_factor(0, 100, one) == pytest.approx(0.1) and lr_factor(9, 100, one) == pytest.approx(1.0)
    assert lr_factor(10, 100, one) == pytest.approx(1.0) and lr_factor(100, 100, one) == pytest.approx(0.01)
    with pytest.raises(ValueError, match="schedule"):
        TrainConfig(schedule="step")


def test_a_model_of_the_old_architecture_is_refused_with_the_command(tmp_path):
    old = tmp_path / "depth_l0_1.00.pt"
    net = FixationCNN("depth", "roi")
    torch.save({"state_dict": net.state_dict(), "modality": "depth", "fixation_m": 1.0}, old)  # no "arch"
    with pytest.raises(ValueError, match=r"old architecture.*scripts/train_perception.py --fixations 1 "
                                         r"--modalities depth"):
        load_model("depth", 1.0, str(old))


def test_train_script_refuses_a_cuda_device_it_does_not_have_and_bad_arguments():
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    script = os.path.join(root, "scripts", "train_perception.py")
    for args, needle in ((["--device", "cuda"], "CUDA"), (["--fixations", "1.5"], "fixations"),
                         (["--lr", "0"], "lr")):
        if needle == "CUDA" and torch.cuda.is_available():
            continue
        p = subprocess.run([sys.executable, script, *args], capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and needle in p.stderr, (args, p.stderr[-500:])


def test_a_true_z_perception_node_starts_without_torch_or_scipy():
    """torch (about 2 s) and scipy.linalg (about 0.3 s) are imported only where used: a true-z
    graph's nodes start without them (issue 33, start-up)."""
    import subprocess
    import sys

    code = ("import sys, cartpole_perception.perception_node, cartpole_control.nodes.hinf_node, "
            "cartpole_sim.nodes.sim_node; from cartpole_perception.estimator import FixationEstimator; "
            "FixationEstimator('true', 1.0); print(sorted(m for m in ('torch', 'scipy.linalg') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "[]"
