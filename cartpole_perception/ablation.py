"""Perception recipe ablation: one cell's dataset, one training budget, one change at a time.

Each variant of ``VARIANTS`` is the base TrainConfig (``base_config``: the ROI network, batch
64, Adam 1e-3, cosine decay) with the named fields changed; every variant trains on the same
generated dataset (same split) for the same number of epochs. ``run`` appends a row per
finished variant to OUT/ablation.jsonl (a variant already there is skipped, so an interrupted
ablation resumes) and writes OUT/ablation.md (test RMSE [mm], images per second, wall time).
scripts/perception_ablation.py is its command line; no ROS.
"""
from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field

from cartpole_sim.cells import cell_name

from cartpole_perception.cnn import MODALITIES
from cartpole_perception.dataset import generate
from cartpole_perception.train import TrainConfig, train

# the shipped recipe's changes of the base (scripts/train_perception.py's defaults)
SHIPPED = {"batch_size": 32, "schedule": "onecycle", "lr": 3e-3}

# name -> changes to the base config (base: the paper's code's network, the paper's optimizer)
VARIANTS = {
    "paper_code": {"arch": "paper_code"},
    "roi": {},
    "roi_batch256": {"batch_size": 256},  # the paper's code's batch
    "roi_onecycle_3e-3": {"schedule": "onecycle", "lr": 3e-3},
    "roi_batch32": {"batch_size": 32},
    "roi_batch128_onecycle_3e-3": {"batch_size": 128, "schedule": "onecycle", "lr": 3e-3},
    "roi_batch32_onecycle_3e-3": {"batch_size": 32, "schedule": "onecycle", "lr": 3e-3},
    "roi_batch16_onecycle_2e-3": {"batch_size": 16, "schedule": "onecycle", "lr": 2e-3},
    # the shipped recipe on the paper's code's network: what the region of interest buys there
    "paper_code_batch32_onecycle_3e-3": {"arch": "paper_code", "batch_size": 32, "schedule": "onecycle",
                                         "lr": 3e-3},
    # the RGB study (cartpole_perception/rgb_study.py): one change each of the shipped recipe
    # (roi_batch32_onecycle_3e-3 above)
    "shipped_luma": {**SHIPPED, "arch": "roi_luma"},  # one luminance channel instead of RGB
    "shipped_bn": {**SHIPPED, "arch": "roi_bn"},  # batch normalization after each convolution
    "shipped_wide": {**SHIPPED, "arch": "roi_wide"},  # twice the channels in the first three layers
    "shipped_huber": {**SHIPPED, "loss": "huber"},  # Huber loss, 5 mm
    "shipped_lr1e-3": {**SHIPPED, "lr": 1e-3},  # a third of the peak learning rate
    # photometric augmentation (train.augment): gain +-10 %, noise 0.02 (5 of 255 grey levels)
    "shipped_photometric": {**SHIPPED, "augment_gain": 0.1, "augment_noise": 0.02},
    "shipped_bn_huber": {**SHIPPED, "arch": "roi_bn", "loss": "huber"},  # the two best changes together
}
TABLE_CAPTION = (
    "Perception recipe ablation (scripts/perception_ablation.py): one dataset per row group "
    "(80/10/10 split), the same epochs, one change at a time. Base: ROI network "
    "(cnn.py), batch 64, Adam 1e-3, cosine decay to 1e-5. images/s is the throughput as "
    "measured, which depends on what else the machine ran: one-thread runs shared the two "
    "cores with other training runs, two-thread runs ran alone.")


@dataclass
class AblationSpec:
    """One cell's dataset and budget, and the variants to train (the flags of the script)."""

    fixation_m: float = 1.0
    modality: str = "depth"
    images: int = 10000
    epochs: int = 10
    seed: int = 0
    variants: list[str] = field(default_factory=lambda: list(VARIANTS))

    def __post_init__(self) -> None:
        if not 0 < self.fixation_m <= 1.0:
            raise ValueError("--fixation must be in (0, 1]")
        if self.modality not in MODALITIES or any(v not in VARIANTS for v in self.variants):
            raise ValueError(f"modality must be one of {tuple(MODALITIES)}, variants of {tuple(VARIANTS)}")

    def key(self, variant: str) -> tuple:
        """What identifies a variant's row in ablation.jsonl."""
        return (variant, self.modality, self.fixation_m, self.images, self.epochs)


def base_config(epochs: int, seed: int) -> TrainConfig:
    """The config every variant changes: batch 64, Adam 1e-3, cosine decay, the ROI network."""
    return TrainConfig(epochs=epochs, batch_size=64, lr=1e-3, schedule="cosine", seed=seed)


def variant_config(name: str, epochs: int, seed: int) -> TrainConfig:
    """base_config with VARIANTS[name]'s fields changed."""
    return TrainConfig(**{**base_config(epochs, seed).__dict__, **VARIANTS[name]})


def dataset_dir(data_dir: str, spec: AblationSpec) -> str:
    """DATA_DIR/<cell>_n<images>_seed<seed>: the ablation's dataset of the cell."""
    return os.path.join(data_dir, f"{cell_name(spec.modality, spec.fixation_m)}_n{spec.images}_seed{spec.seed}")


def model_file(work_dir: str, spec: AblationSpec, variant: str) -> str:
    """WORK_DIR/<cell>_n<images>_<variant>_e<epochs>.pt: where a variant's model goes."""
    return os.path.join(work_dir, f"{cell_name(spec.modality, spec.fixation_m)}_n{spec.images}_{variant}_e{spec.epochs}.pt")


def load_rows(store: str) -> dict[tuple, dict]:
    """The rows of ablation.jsonl by (variant, modality, fixation, images, epochs); {} if none."""
    done = {}
    if os.path.exists(store):
        with open(store) as f:
            for line in f:
                r = json.loads(line)
                done[(r["variant"], r["modality"], r["fixation"], r["images"], r["epochs"])] = r
    return done


def variant_row(name: str, spec: AblationSpec, meta: dict, threads: int) -> dict:
    """A variant's row from its training metadata (train.train's return): test and final train
    RMSE [mm], wall time [s], images per second, torch threads."""
    return {"variant": name, "modality": spec.modality, "fixation": spec.fixation_m, "images": spec.images,
            "epochs": spec.epochs, "changes": VARIANTS[name], "test_rmse_mm": meta["test_rmse_mm"],
            "train_time_s": meta["train_time_s"],
            "images_per_s": meta["image_passes"] / meta["train_time_s"],
            "final_train_rmse_mm": 1e3 * meta["curve"][-1]["train_mse"] ** 0.5,
            "threads": threads}


def table(rows: list[dict]) -> str:
    """ablation.md's table, grouped by modality, fixation, images and epochs."""
    rows = sorted(rows, key=lambda r: (r["modality"], r["fixation"], r["images"], r["epochs"]))
    lines = ["| modality | l0 | images | epochs | variant | change from the base | test RMSE mm | "
             "train RMSE mm | images/s | threads | wall s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['modality']} | {r['fixation']:.1f} | {r['images']} | {r['epochs']} | {r['variant']} | "
                     f"{json.dumps(r['changes']) if r['changes'] else 'base'} | {r['test_rmse_mm']:.3f} | "
                     f"{r['final_train_rmse_mm']:.3f} | {r['images_per_s']:.0f} | {r.get('threads', '-')} | "
                     f"{r['train_time_s']:.0f} |")
    return "\n".join(lines)


def run(spec: AblationSpec, data_dir: str, work_dir: str, out_dir: str, threads: int | None = None) -> int:
    """Generate the dataset, train every variant not yet in out_dir/ablation.jsonl (a JSON line
    each on stdout), write out_dir/ablation.md and print its table to stderr. threads: torch
    threads (None: torch's default). Returns 0."""
    import torch

    if threads:
        torch.set_num_threads(threads)
    data = dataset_dir(data_dir, spec)
    generate(data, spec.fixation_m, spec.modality, spec.images, seed=spec.seed)
    os.makedirs(out_dir, exist_ok=True)
    store = os.path.join(out_dir, "ablation.jsonl")
    done = load_rows(store)
    for name in spec.variants:
        if spec.key(name) in done:
            continue
        meta = train(data, model_file(work_dir, spec, name), variant_config(name, spec.epochs, spec.seed))
        row = variant_row(name, spec, meta, torch.get_num_threads())
        print(json.dumps(row), flush=True)
        with open(store, "a") as f:
            f.write(json.dumps(row) + "\n")
        done[spec.key(name)] = row
    text = table(list(done.values()))
    with open(os.path.join(out_dir, "ablation.md"), "w") as f:
        f.write(TABLE_CAPTION + "\n\n" + text + "\n")
    print(text, file=sys.stderr)
    return 0
