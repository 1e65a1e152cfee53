"""Train the perception CNN on a generated dataset: MSE on z with Adam, early stopping.

The dataset is split (seeded) into train / validation / test. The learning rate follows a cosine
from ``lr`` down to ``lr * final_lr_fraction`` over ``epochs``; the best checkpoint by validation
loss is kept; the learning curve is saved as PNG. The paper's metric is the RMSE of z on the
held-out test set normalized by the range of z (Sec. 3.2: 0.03% depth, 0.25% RGB).
"""
from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch
from tqdm import tqdm

from .cnn import FixationCNN, preprocess
from .dataset import load


@dataclass
class TrainConfig:
    epochs: int = 100
    batch_size: int = 64
    lr: float = 1e-3
    val_fraction: float = 0.1
    test_fraction: float = 0.1
    patience: int = 10  # epochs without a better validation loss before stopping
    final_lr_fraction: float = 0.01  # cosine decay of the learning rate to lr * this
    seed: int = 0


def split(n: int, cfg: TrainConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    idx = np.random.default_rng(cfg.seed).permutation(n)
    n_test, n_val = int(round(n * cfg.test_fraction)), int(round(n * cfg.val_fraction))
    return idx[n_test + n_val:], idx[n_test:n_test + n_val], idx[:n_test]


def _mse(net, x, y, batch: int) -> float:
    net.eval()
    with torch.no_grad():
        err = sum(torch.sum((net(x[i:i + batch]) - y[i:i + batch]) ** 2).item() for i in range(0, len(x), batch))
    return err / max(len(x), 1)


def train(dataset_dir: str, out_path: str, cfg: TrainConfig = TrainConfig(), progress: bool = True) -> dict:
    """Train on dataset_dir, save the best model to out_path (+ .json metadata, .png curve)."""
    images, z, settings = load(dataset_dir)
    modality = settings["modality"]
    x, y = preprocess(images, modality), torch.from_numpy(z.astype(np.float32))
    tr, va, te = split(len(y), cfg)
    torch.manual_seed(cfg.seed)
    net = FixationCNN(modality)
    net.set_output_scale(z[tr])
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(cfg.epochs, 1),
                                                       eta_min=cfg.lr * cfg.final_lr_fraction)
    rng = np.random.default_rng(cfg.seed + 1)
    curve, best, best_state, stale = [], float("inf"), None, 0
    t0 = time.monotonic()
    for epoch in tqdm(range(cfg.epochs), desc=f"train {modality}", disable=not progress):
        net.train()
        order = rng.permutation(tr)
        total = 0.0
        for i in range(0, len(order), cfg.batch_size):
            b = order[i:i + cfg.batch_size]
            opt.zero_grad()
            loss = torch.mean((net(x[b]) - y[b]) ** 2)
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
        sched.step()
        val = _mse(net, x[va], y[va], 256) if len(va) else total / len(tr)
        curve.append({"epoch": epoch + 1, "train_mse": total / len(tr), "val_mse": val})
        if val < best:
            best, best_state, stale = val, {k: v.clone() for k, v in net.state_dict().items()}, 0
        else:
            stale += 1
            if stale >= cfg.patience:
                break
    net.load_state_dict(best_state)
    test_idx = te if len(te) else va
    rmse = float(np.sqrt(_mse(net, x[test_idx], y[test_idx], 256)))
    z_range = float(z.max() - z.min())
    meta = {"modality": modality, "fixation_m": settings["fixation_m"], "dataset": os.path.abspath(dataset_dir),
            "dataset_size": int(len(y)), "config": asdict(cfg), "epochs_run": len(curve),
            "best_val_mse": best, "test_rmse_mm": rmse * 1e3, "test_nrmse_percent": 100 * rmse / z_range,
            "z_range_m": z_range, "train_time_s": time.monotonic() - t0,
            "machine": f"{platform.machine()}, {os.cpu_count()} cpus, torch {torch.__version__}"}
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    torch.save({"state_dict": net.state_dict(), "modality": modality, "fixation_m": settings["fixation_m"]}, out_path)
    with open(os.path.splitext(out_path)[0] + ".json", "w") as f:
        json.dump({**meta, "curve": curve}, f, indent=1)
    plot_curve(curve, os.path.splitext(out_path)[0] + ".png", f"{modality}, l0 = {settings['fixation_m']}")
    return {**meta, "curve": curve}


def plot_curve(curve: list[dict], path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ep = [c["epoch"] for c in curve]
    ax.semilogy(ep, [c["train_mse"] for c in curve], label="train")
    ax.semilogy(ep, [c["val_mse"] for c in curve], label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE of z [m^2]")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
