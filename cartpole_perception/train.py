"""Train the perception CNN on a generated dataset: MSE (or Huber) on z with Adam, resumable.

The dataset is split (seeded) into train / validation / test and kept in memory, preprocessed
and cropped, in float32. The learning rate follows ``schedule``: ``cosine`` decays from ``lr``
to ``lr * final_lr_fraction`` over ``epochs``; ``onecycle`` warms up linearly over
``warmup_fraction`` of the steps to ``lr`` and then decays by a cosine to the same floor (both
per optimizer step). The model with the best validation loss is kept; the learning curve is
saved as PNG. The paper's metric is the RMSE of z on held-out images normalized by the range
of z (Sec. 3.2: 0.03% depth, 0.25% RGB).

Every finished epoch writes a checkpoint (weights, optimizer, schedule, curve, best weights);
a run that stops or is killed resumes from the last finished epoch and, on the same machine
and thread count, ends with the same model as an uninterrupted run: the batch order of each
epoch is drawn from a generator seeded by (seed, epoch), and nothing else is random.
"""
from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch

from cartpole_sim.result_store import display_path
from tqdm import tqdm

from cartpole_perception.cnn import DEFAULT_ARCH, SPECS, FixationCNN, preprocess
from cartpole_perception.dataset import load

SCHEDULES = ("cosine", "onecycle")
LOSSES = ("mse", "huber")
CHECKPOINT_VERSION = 1


@dataclass
class TrainConfig:
    epochs: int = 40
    batch_size: int = 32
    lr: float = 3e-3  # the peak learning rate
    schedule: str = "onecycle"
    warmup_fraction: float = 0.05  # onecycle only: share of the steps spent warming up
    final_lr_fraction: float = 0.01  # the schedule ends at lr * this
    val_fraction: float = 0.1
    test_fraction: float = 0.1
    patience: int = 0  # stop after this many epochs without a better validation loss; 0: never
    seed: int = 0
    arch: str = DEFAULT_ARCH
    loss: str = "mse"  # "huber": quadratic within huber_delta_m of z, linear beyond (robust)
    huber_delta_m: float = 0.005
    # Photometric augmentation of training batches, geometry untouched (the camera is fixed, so a
    # shift, flip or scale would teach poses the deployed camera never sees): each image's input
    # is multiplied by a gain drawn from U[1 - augment_gain, 1 + augment_gain] and gets i.i.d.
    # Gaussian noise of std augment_noise (input units: [0, 1] for RGB, metres for depth). 0: off.
    augment_gain: float = 0.0
    augment_noise: float = 0.0

    def __post_init__(self) -> None:
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {self.schedule!r}")
        if self.loss not in LOSSES or not self.huber_delta_m > 0:
            raise ValueError(f"loss must be one of {LOSSES} and huber_delta_m > 0, got {self.loss!r}, "
                             f"{self.huber_delta_m}")
        if not 0 <= self.augment_gain < 1 or self.augment_noise < 0:
            raise ValueError(f"augment_gain must be in [0, 1) and augment_noise >= 0, got "
                             f"{self.augment_gain}, {self.augment_noise}")
        if self.arch not in SPECS:
            raise ValueError(f"arch must be one of {tuple(SPECS)}, got {self.arch!r}")
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise ValueError("epochs and batch_size must be >= 1 and lr > 0")


def split(n: int, cfg: TrainConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    idx = np.random.default_rng(cfg.seed).permutation(n)
    n_test, n_val = int(round(n * cfg.test_fraction)), int(round(n * cfg.val_fraction))
    return idx[n_test + n_val:], idx[n_test:n_test + n_val], idx[:n_test]


def lr_factor(step: int, total: int, cfg: TrainConfig) -> float:
    """Learning rate / cfg.lr after `step` of `total` optimizer steps."""
    lo = cfg.final_lr_fraction
    warm = int(round(cfg.warmup_fraction * total)) if cfg.schedule == "onecycle" else 0
    if step < warm:
        return (step + 1) / warm
    t = min((step - warm) / max(total - warm, 1), 1.0)
    return lo + (1 - lo) * 0.5 * (1 + math.cos(math.pi * t))


def _mse(net, x, y, batch: int, device) -> float:
    net.eval()
    with torch.no_grad():
        err = sum(torch.sum((net(_to(x[i:i + batch], device)) - y[i:i + batch].to(device)) ** 2).item()
                  for i in range(0, len(x), batch))
    return err / max(len(x), 1)


def augment(x: torch.Tensor, cfg: TrainConfig, generator: torch.Generator) -> torch.Tensor:
    """A training batch (N, C, h, w) with cfg's photometric augmentation (a new tensor; x itself
    when both are off)."""
    if not (cfg.augment_gain or cfg.augment_noise):
        return x
    gain = 1 + cfg.augment_gain * (2 * torch.rand((len(x), 1, 1, 1), generator=generator) - 1)
    return x * gain + cfg.augment_noise * torch.randn(x.shape, generator=generator)


def _to(x: torch.Tensor, device) -> torch.Tensor:
    return x.to(device).contiguous(memory_format=torch.channels_last)


def checkpoint_path(out_path: str) -> str:
    """Where train() keeps its per-epoch checkpoint for a model saved at out_path."""
    return os.path.splitext(out_path)[0] + ".ckpt"


def train(dataset_dir: str, out_path: str, cfg: TrainConfig = TrainConfig(), progress: bool = True,
          device: str = "cpu", fresh: bool = False,
          on_batch: Callable[[int, int], None] | None = None) -> dict:
    """Train on dataset_dir, save the best model to out_path (+ .json metadata, .png curve).

    Resumes from ``checkpoint_path(out_path)`` unless ``fresh``; a checkpoint of another config
    or dataset is refused. ``on_batch(epoch, batch)`` is called before every optimizer step
    (epochs count from 0), for progress hooks and to test interruption.
    """
    images, z, settings = load(dataset_dir)
    modality = settings["modality"]
    spec = SPECS[cfg.arch]
    x = preprocess(images, modality, spec)
    del images
    y = torch.from_numpy(z.astype(np.float32))
    tr, va, te = split(len(y), cfg)
    torch.manual_seed(cfg.seed)
    net = FixationCNN(modality, spec)
    net.set_output_scale(z[tr])
    net = net.to(device).to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    steps_per_epoch = math.ceil(len(tr) / cfg.batch_size)
    total_steps = cfg.epochs * steps_per_epoch
    identity = {"config": asdict(cfg), "dataset": settings, "version": CHECKPOINT_VERSION}
    state = {"epoch": 0, "curve": [], "best": float("inf"), "best_state": None, "train_time_s": 0.0,
             "stale": 0}
    ckpt_file = checkpoint_path(out_path)
    if os.path.exists(ckpt_file) and not fresh:
        ckpt = torch.load(ckpt_file, map_location=device, weights_only=False)
        if ckpt["identity"] != identity:
            raise ValueError(f"{ckpt_file} is a checkpoint of another run ({ckpt['identity']}); "
                             f"delete it or train with fresh=True (--fresh)")
        net.load_state_dict(ckpt["net"])
        opt.load_state_dict(ckpt["opt"])
        state = ckpt["state"]
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    bar = tqdm(total=cfg.epochs, initial=state["epoch"], desc=f"train {modality} {cfg.arch}",
               disable=not progress, unit="epoch")
    while state["epoch"] < cfg.epochs and not (cfg.patience and state["stale"] >= cfg.patience):
        epoch, t0 = state["epoch"], time.monotonic()
        net.train()
        order = tr[np.random.default_rng([cfg.seed, epoch]).permutation(len(tr))]
        noise = torch.Generator().manual_seed(cfg.seed * 100_003 + epoch)  # resumes like the order
        total = 0.0
        for b_i, i in enumerate(range(0, len(order), cfg.batch_size)):
            if on_batch is not None:
                on_batch(epoch, b_i)
            for g in opt.param_groups:
                g["lr"] = cfg.lr * lr_factor(epoch * steps_per_epoch + b_i, total_steps, cfg)
            b = order[i:i + cfg.batch_size]
            opt.zero_grad()
            err = net(_to(augment(x[b], cfg, noise), device)) - y[b].to(device)
            mse = torch.mean(err ** 2)
            loss = mse if cfg.loss == "mse" else torch.nn.functional.huber_loss(
                err, torch.zeros_like(err), delta=cfg.huber_delta_m)
            loss.backward()
            opt.step()
            total += mse.item() * len(b)
        val = _mse(net, x[va], y[va], 512, device) if len(va) else total / len(tr)
        state["train_time_s"] += time.monotonic() - t0
        state["curve"].append({"epoch": epoch + 1, "train_mse": total / len(tr), "val_mse": val,
                               "lr": opt.param_groups[0]["lr"], "time_s": state["train_time_s"]})
        if val < state["best"]:
            state["best"], state["stale"] = val, 0
            state["best_state"] = {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}
        else:
            state["stale"] += 1
        state["epoch"] = epoch + 1
        _save_atomic({"identity": identity, "net": net.state_dict(), "opt": opt.state_dict(),
                      "state": state}, ckpt_file)
        bar.update(1)
        bar.set_postfix(val_rmse_mm=f"{1e3 * math.sqrt(val):.3f}")
    bar.close()
    net.load_state_dict(state["best_state"])
    test_idx = te if len(te) else va
    rmse = float(np.sqrt(_mse(net, x[test_idx], y[test_idx], 512, device)))
    z_range = float(z.max() - z.min())
    meta = {"modality": modality, "fixation_m": settings["fixation_m"], "arch": spec.to_dict(),
            "dataset": display_path(dataset_dir), "dataset_size": int(len(y)),
            "train_size": int(len(tr)), "config": asdict(cfg), "epochs_run": len(state["curve"]),
            "image_passes": int(len(state["curve"]) * len(tr)), "best_val_mse": state["best"],
            "test_rmse_mm": rmse * 1e3, "test_nrmse_percent": 100 * rmse / z_range,
            "z_range_m": z_range, "train_time_s": state["train_time_s"], "device": device,
            "machine": f"{platform.machine()}, {os.cpu_count()} cpus, {torch.get_num_threads()} torch "
                       f"threads, torch {torch.__version__}"}
    net = net.cpu().to(memory_format=torch.contiguous_format)
    _save_atomic({"state_dict": net.state_dict(), "modality": modality, "fixation_m": settings["fixation_m"],
                  "arch": spec.to_dict()}, out_path)
    with open(os.path.splitext(out_path)[0] + ".json", "w") as f:
        json.dump({**meta, "curve": state["curve"]}, f, indent=1)
    plot_curve(state["curve"], os.path.splitext(out_path)[0] + ".png", f"{modality}, l0 = {settings['fixation_m']}")
    return {**meta, "curve": state["curve"]}


def _save_atomic(obj, path: str) -> None:
    tmp = path + ".tmp"
    torch.save(obj, tmp)
    os.replace(tmp, path)  # a checkpoint is there whole or not at all


def plot_curve(curve: list[dict], path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ep = [c["epoch"] for c in curve]
    ax.semilogy(ep, [1e3 * math.sqrt(c["train_mse"]) for c in curve], label="train")
    ax.semilogy(ep, [1e3 * math.sqrt(c["val_mse"]) for c in curve], label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("RMSE of z [mm]")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
