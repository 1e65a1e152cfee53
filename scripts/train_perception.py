#!/usr/bin/env python3
"""Generate perception datasets and train the fixation CNN, for one cell or many.

A cell is a fixation l0 and a modality (depth | rgb). For each cell the dataset goes to
DATA_DIR/<modality>_l0_<l0>/ (rendered once, resumable) and the model to
cartpole_perception/models/<modality>_l0_<l0>.pt with .json metadata (command, seed, dataset
size, epochs, wall time, machine, test RMSE normalized and in mm, learning curve) and a .png
learning curve. Training checkpoints every epoch beside the model (<cell>.ckpt, not shipped);
rerunning the same command resumes a stopped or killed run from its last finished epoch
(--fresh starts over). The defaults are the recipe of the shipped models (README, Perception).
The last stdout line is a JSON list of the cells' metrics. The training of cells is
cartpole_perception/train_cells.py.

Examples:
  python scripts/train_perception.py --fixations 1.0 --modalities depth
  python scripts/train_perception.py --fixations 1.0 0.9 0.8 0.7 --modalities depth rgb
  python scripts/train_perception.py --fixations 1.0 --arch paper_code --device cuda
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Copies of the package's constants (test/test_scripts_cli.py checks each against its source); the
# package is imported after parsing, so that --help needs no torch.
SPECS = ("paper_code", "roi", "roi_luma", "roi_bn", "roi_wide")  # the keys of cartpole_perception.cnn.SPECS
SCHEDULES = ("cosine", "onecycle")  # cartpole_perception.train.SCHEDULES
LOSSES = ("mse", "huber")  # cartpole_perception.train.LOSSES
# the defaults of cartpole_perception.train.TrainConfig that the flags below give
DEFAULTS = argparse.Namespace(epochs=40, batch_size=32, lr=3e-3, schedule="onecycle", arch="roi", patience=0,
                              loss="mse")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0],
                    help="l0 [m] of the cells, each in (0, 1] (default: 1.0)")
    ap.add_argument("--modalities", nargs="+", choices=("depth", "rgb"), default=["depth"],
                    help="the cells' images (default: depth)")
    ap.add_argument("--images", type=int, default=40000, help="dataset size per cell (paper: 40,000)")
    ap.add_argument("--epochs", type=int, default=DEFAULTS.epochs, help="the schedule's length")
    ap.add_argument("--batch-size", type=int, default=DEFAULTS.batch_size, help="minibatch size (default: %(default)s)")
    ap.add_argument("--lr", type=float, default=DEFAULTS.lr, help="peak learning rate")
    ap.add_argument("--schedule", choices=SCHEDULES, default=DEFAULTS.schedule,
                    help="the learning-rate schedule (default: %(default)s)")
    ap.add_argument("--arch", choices=tuple(SPECS), default=DEFAULTS.arch,
                    help="roi: four convolutions on the pole's 94 x 32 region (default); "
                         "paper_code: the paper's code's five convolutions on the whole image; "
                         "roi_luma, roi_bn, roi_wide: roi on one luminance channel, with batch "
                         "normalization, with twice the channels (the RGB study, cnn.py)")
    ap.add_argument("--loss", choices=LOSSES, default=DEFAULTS.loss,
                    help="mse (default) or huber (quadratic within 5 mm, linear beyond)")
    ap.add_argument("--patience", type=int, default=DEFAULTS.patience, help="0: no early stopping")
    ap.add_argument("--seed", type=int, default=0,
                    help="seed of the datasets' poses and of the training (default: 0)")
    ap.add_argument("--device", default="cpu", help="cpu, cuda, cuda:1, ...")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's, all cores)")
    ap.add_argument("--fresh", action="store_true", help="ignore a checkpoint and train from scratch")
    ap.add_argument("--data-dir", default=os.path.join(ROOT, "data", "perception"),
                    help="where the datasets are rendered, DATA_DIR/<modality>_l0_<l0>/ (default: data/perception)")
    ap.add_argument("--model-dir", default=None, help="default: cartpole_perception/models")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if any(not 0 < f <= 1.0 for f in a.fixations):
        ap.error("fixations must be in (0, 1]")
    if a.images < 10:
        ap.error("--images must be >= 10")
    if a.threads is not None and a.threads < 1:
        ap.error("--threads must be >= 1")
    from cartpole_perception.train import TrainConfig
    from cartpole_perception.train_cells import check_device, train_cells

    try:
        check_device(a.device)
        cfg = TrainConfig(epochs=a.epochs, batch_size=a.batch_size, lr=a.lr, schedule=a.schedule,
                          patience=a.patience, seed=a.seed, arch=a.arch, loss=a.loss)
    except ValueError as e:
        ap.error(str(e))
    command = " ".join(["python", "scripts/train_perception.py"] + (sys.argv[1:] if argv is None else list(argv)))
    results = train_cells(a.fixations, a.modalities, cfg, a.images, a.data_dir, a.model_dir, a.device, a.fresh,
                          command, a.threads)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
