"""Generate the perception datasets and train the fixation CNN of one cell or many.

A cell here is a fixation l0 [m] and a modality (depth | rgb), named by cartpole_sim/cells.py
(the CNNs are named without the plant). For each cell ``train_cell`` renders the dataset to
DATA_DIR/<cell>/ (once, resumable) and trains the model to
cartpole_perception/models/<cell>.pt (or MODEL_DIR/<cell>.pt), resuming from its checkpoint
unless fresh, then adds to its .json metadata the command, the seed, the paper's budget and
the device's name. ``train_cells`` does every cell and returns their metrics;
scripts/train_perception.py is its command line.
"""
from __future__ import annotations

import json
import os
import platform
import sys

from cartpole_sim.cells import cell_name

from cartpole_perception.dataset import generate
from cartpole_perception.estimator import model_path
from cartpole_perception.train import TrainConfig, train

PAPER_BUDGET = {"images": 40000, "max_epochs": 1000}  # Sec. 3.2 and Appendix G


def check_device(device: str) -> None:
    """ValueError if `device` is a CUDA device that torch cannot see here."""
    import torch

    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"--device {device}: torch {torch.__version__} sees no CUDA device here")


def device_name(device: str) -> str:
    """The GPU's name for a CUDA device, else the CPU's (platform.processor, or the machine)."""
    import torch

    if device.startswith("cuda"):
        return torch.cuda.get_device_name(device)
    return platform.processor() or platform.machine()


def model_out(modality: str, fixation_m: float, model_dir: str | None = None) -> str:
    """Where a cell's model goes: the shipped path (estimator.model_path) or its name in model_dir."""
    out = model_path(modality, fixation_m)
    return os.path.join(model_dir, os.path.basename(out)) if model_dir else out


def record_run(meta_path: str, command: str, seed: int, device: str) -> None:
    """Add command, seed, paper_budget and device_name to the model's .json metadata."""
    with open(meta_path) as f:
        full = json.load(f)
    full.update({"command": command, "seed": seed, "paper_budget": PAPER_BUDGET, "device_name": device_name(device)})
    with open(meta_path, "w") as f:
        json.dump(full, f, indent=1)


def train_cell(fixation_m: float, modality: str, cfg: TrainConfig, images: int, data_dir: str,
               model_dir: str | None = None, device: str = "cpu", fresh: bool = False, command: str = "") -> dict:
    """Dataset and model of one cell (see the module docstring). Returns its metrics: fixation,
    modality, nrmse_percent, rmse_mm, epochs, images and train_time_s [s]."""
    data = os.path.join(data_dir, cell_name(modality, fixation_m))
    generate(data, fixation_m, modality, images, seed=cfg.seed)
    out = model_out(modality, fixation_m, model_dir)
    meta = train(data, out, cfg, device=device, fresh=fresh)
    record_run(os.path.splitext(out)[0] + ".json", command, cfg.seed, device)
    print(f"{modality} l0={fixation_m}: test RMSE {meta['test_rmse_mm']:.3f} mm "
          f"(nRMSE {meta['test_nrmse_percent']:.4f}%), {meta['epochs_run']} epochs, "
          f"{meta['train_time_s']:.0f} s", file=sys.stderr)
    return {"fixation": fixation_m, "modality": modality, "nrmse_percent": meta["test_nrmse_percent"],
            "rmse_mm": meta["test_rmse_mm"], "epochs": meta["epochs_run"],
            "images": meta["dataset_size"], "train_time_s": meta["train_time_s"]}


def train_cells(fixations: list[float], modalities: list[str], cfg: TrainConfig, images: int, data_dir: str,
                model_dir: str | None = None, device: str = "cpu", fresh: bool = False, command: str = "",
                threads: int | None = None) -> list[dict]:
    """train_cell for every fixation x modality, on `threads` torch threads (None: torch's)."""
    import torch

    if threads is not None:
        torch.set_num_threads(threads)
    return [train_cell(l0, modality, cfg, images, data_dir, model_dir, device, fresh, command)
            for l0 in fixations for modality in modalities]
