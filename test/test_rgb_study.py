"""The RGB study's pieces (issue 32): the study's network and loss changes, the renderer's
information floor, and the report's arithmetic."""
import json

import numpy as np
import pytest
import torch

from cartpole_perception.cnn import LUMA_WEIGHTS, SPECS, CnnSpec, FixationCNN, preprocess
from cartpole_perception.dataset import generate
from cartpole_perception.estimator import FixationEstimator
from cartpole_perception.information_floor import floor_from_runs, identical_runs, information_floor
from cartpole_perception.train import TrainConfig, train
from cartpole_sim.experiments import rgb_study


def _rgb(n=3):
    return np.random.default_rng(1).integers(0, 256, (n, 120, 100, 3), dtype=np.uint8)


def test_luma_input_is_one_bt601_channel_of_the_region():
    images = _rgb()
    x = preprocess(images, "rgb", "roi_luma")
    (r0, r1), (c0, c1) = SPECS["roi"].rows, SPECS["roi"].cols
    assert x.shape == (3, 1, r1 - r0, c1 - c0)
    want = images[1, 40, 50].astype(float) @ np.array(LUMA_WEIGHTS) / 255
    assert float(x[1, 0, 40 - r0, 50 - c0]) == pytest.approx(want, abs=1e-6)
    net = FixationCNN("rgb", "roi_luma")
    assert net.features[0].in_channels == 1 and net(x).shape == (3,)
    # depth ignores colour: one channel either way
    assert SPECS["roi_luma"].in_channels("depth") == 1 and SPECS["roi"].in_channels("rgb") == 3


def test_batch_norm_and_wide_specs_build_and_old_checkpoint_dicts_still_load():
    bn = FixationCNN("rgb", "roi_bn")
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in bn.features) == 4
    wide = FixationCNN("rgb", "roi_wide")
    assert [m.out_channels for m in wide.features if isinstance(m, torch.nn.Conv2d)] == [64, 128, 256, 256]
    for name in ("roi_luma", "roi_bn", "roi_wide"):
        assert CnnSpec.from_dict(SPECS[name].to_dict()) == SPECS[name]
    old = {k: v for k, v in SPECS["roi"].to_dict().items() if k not in ("colour", "norm")}
    assert CnnSpec.from_dict(old) == SPECS["roi"]  # the shipped models' checkpoints predate the fields
    with pytest.raises(ValueError, match="colour"):
        CnnSpec("x", (32,), (0, 10), (0, 10), colour="hsv")


def test_huber_training_runs_saves_its_config_and_reloads_with_luma(tmp_path):
    data = tmp_path / "data"
    generate(str(data), 1.0, "rgb", 24, seed=0, shard_size=24, progress=False)
    cfg = TrainConfig(epochs=2, batch_size=8, arch="roi_luma", loss="huber", val_fraction=0.25, test_fraction=0.25)
    out = tmp_path / "rgb_l0_1.00.pt"
    meta = train(str(data), str(out), cfg, progress=False)
    assert meta["config"]["loss"] == "huber" and meta["arch"]["colour"] == "luma"
    assert all(np.isfinite(c["train_mse"]) for c in meta["curve"])
    est = FixationEstimator("rgb", 1.0, model_file=str(out))
    assert np.isfinite(est.from_image(_rgb(1)[0]))
    with pytest.raises(ValueError, match="loss"):
        TrainConfig(loss="l3")


def test_identical_runs_and_the_floor_of_runs():
    assert identical_runs(["a", "a", "b", "c", "c", "c"]) == [(0, 1), (2, 2), (3, 5)]
    assert identical_runs(["a"]) == [(0, 0)]
    # one run of 12 mm holding every sample: error uniform over +-6 mm, RMS 12 / sqrt(12) mm
    f = floor_from_runs(np.array([0.012]), np.array([10]))
    assert f["rmse_floor_mm"] == pytest.approx(12 / np.sqrt(12)) and f["max_floor_mm"] == pytest.approx(6)
    # runs weigh by their samples
    f = floor_from_runs(np.array([0.001, 0.004]), np.array([3, 1]))
    assert f["rmse_floor_mm"] == pytest.approx(np.sqrt((3 * 1 + 16) / 12 / 4))
    with pytest.raises(ValueError):
        floor_from_runs(np.array([]), np.array([]))


def test_the_rgb_floor_is_measured_from_renders_and_depth_has_a_finer_one():
    """On one line at a 10 mm step RGB images repeat (runs longer than a step) while depth,
    metric and not quantized to 8 bits, changes at every step."""
    rgb = information_floor(1.0, lines=1, step_m=0.01)
    depth = information_floor(1.0, lines=1, step_m=0.01, modality="depth")
    assert rgb["renders"] == depth["renders"] == 121
    assert depth["runs"] == 121 and depth["mean_run_mm"] == pytest.approx(10, rel=0.05)
    assert rgb["runs"] < 121 and rgb["mean_run_mm"] > depth["mean_run_mm"]
    with pytest.raises(ValueError):
        information_floor(1.0, lines=0)


def _row(variant, rmse, images=1000, epochs=5, modality="rgb", l0=1.0):
    return {"variant": variant, "modality": modality, "fixation": l0, "images": images, "epochs": epochs,
            "changes": {} if variant == rgb_study.BASE else {"x": 1}, "test_rmse_mm": rmse, "train_time_s": 10.0}


def test_report_groups_changes_against_the_base_and_states_the_conclusion(tmp_path):
    rows = rgb_study.rgb_rows([_row(rgb_study.BASE, 10.0), _row("shipped_bn", 6.0), _row("shipped_luma", 12.0),
                               _row("roi", 30.0),  # a variant of the ablation's own base: not a study change
                               _row(rgb_study.BASE, 5.0, images=4000), _row("x", 1.0, modality="depth"),
                               _row("y", 1.0, l0=0.7)], 1.0)
    assert len(rows) == 5
    groups = rgb_study.one_change_groups(rows)
    assert [g["images"] for g in groups] == [1000, 4000]
    assert [c["variant"] for c in groups[0]["changes"]] == ["shipped_bn", "shipped_luma"]
    assert groups[0]["changes"][0]["ratio"] == pytest.approx(0.6)
    budget = rgb_study.budget_axis(rows)
    assert [b["test_rmse_mm"] for b in budget] == [10.0, 5.0]
    floors = [{"fixation_m": 1.0, "lines": 2, "renders": 10, "runs": 5, "mean_run_mm": 1.0, "rmse_floor_mm": 0.5,
               "max_floor_mm": 2.0}]
    out = rgb_study.write_report(str(tmp_path), "cmd", floors, {1.0: 8.0}, rows, 1.0, None)
    assert "0.50 mm at l0 = 1.0" in out["conclusion"] and "8.00" in out["conclusion"]
    assert "best single change is shipped_bn (6.00 mm, x0.60)" in out["conclusion"]
    assert "from 10.00 mm (1,000 x 5) to 5.00 mm (4,000 x 5)" in out["conclusion"]
    text = (tmp_path / "rgb_study.md").read_text()
    assert "| shipped_bn |" in text and json.loads((tmp_path / "rgb_study.json").read_text())["budget"] == budget
