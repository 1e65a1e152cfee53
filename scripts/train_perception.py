#!/usr/bin/env python3
"""Generate perception datasets and train the Appendix G CNN, for one cell or many.

A cell is a fixation l0 and a modality (depth | rgb). For each cell the dataset goes to
DATA_DIR/<modality>_l0_<l0>/ (resumable) and the model to
cartpole_perception/models/<modality>_l0_<l0>.pt with .json metadata (command, seed, dataset
size, epochs, test RMSE normalized and in mm, training time, machine) and a .png learning curve.
The last stdout line is a JSON list of the cells' metrics.

Examples:
  python scripts/train_perception.py --fixations 1.0 --modalities depth --images 2000 --epochs 10
  python scripts/train_perception.py --fixations 1.0 0.9 0.8 0.7 --modalities depth rgb --images 40000
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from cartpole_perception.dataset import generate  # noqa: E402
from cartpole_perception.estimator import model_path  # noqa: E402
from cartpole_perception.train import TrainConfig, train  # noqa: E402


PAPER_BUDGET = {"images": 40000, "max_epochs": 1000}  # Sec. 3.2 and Appendix G


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0])
    ap.add_argument("--modalities", nargs="+", choices=("depth", "rgb"), default=["depth"])
    ap.add_argument("--images", type=int, default=40000, help="dataset size per cell (paper: 40,000)")
    ap.add_argument("--epochs", type=int, default=100, help="at most (paper: up to 1,000, early stopping)")
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--patience", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data-dir", default=os.path.join(ROOT, "data", "perception"))
    ap.add_argument("--model-dir", default=None, help="default: cartpole_perception/models")
    a = ap.parse_args(argv)
    if any(not 0 < f <= 1.0 for f in a.fixations):
        ap.error("fixations must be in (0, 1]")
    if a.images < 10:
        ap.error("--images must be >= 10")
    cfg = TrainConfig(epochs=a.epochs, batch_size=a.batch_size, lr=a.lr, patience=a.patience, seed=a.seed)
    results = []
    for l0 in a.fixations:
        for modality in a.modalities:
            data = os.path.join(a.data_dir, f"{modality}_l0_{l0:.2f}")
            generate(data, l0, modality, a.images, seed=a.seed)
            out = model_path(modality, l0)
            if a.model_dir:
                out = os.path.join(a.model_dir, os.path.basename(out))
            meta = train(data, out, cfg)
            meta_path = os.path.splitext(out)[0] + ".json"
            with open(meta_path) as f:
                full = json.load(f)
            full["command"] = " ".join([os.path.basename(sys.executable), "scripts/train_perception.py"] + sys.argv[1:])
            full["seed"] = a.seed
            full["paper_budget"] = PAPER_BUDGET
            full["reduced_budget"] = a.images < PAPER_BUDGET["images"] or a.epochs < PAPER_BUDGET["max_epochs"]
            with open(meta_path, "w") as f:
                json.dump(full, f, indent=1)
            print(f"{modality} l0={l0}: test nRMSE {meta['test_nrmse_percent']:.3f}% "
                  f"({meta['test_rmse_mm']:.2f} mm), {meta['epochs_run']} epochs, {meta['train_time_s']:.0f} s",
                  file=sys.stderr)
            results.append({"fixation": l0, "modality": modality, "nrmse_percent": meta["test_nrmse_percent"],
                            "rmse_mm": meta["test_rmse_mm"], "epochs": meta["epochs_run"],
                            "images": meta["dataset_size"]})
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
