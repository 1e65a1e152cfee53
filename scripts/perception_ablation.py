#!/usr/bin/env python3
"""Perception recipe ablation: one cell's dataset, one training budget, one change at a time.

Each variant is the base TrainConfig with the named fields changed; every variant trains on the
same generated dataset (same split) for the same number of epochs. Results go to
OUT/ablation.jsonl (a finished variant is skipped when rerun, so an interrupted ablation
resumes) and OUT/ablation.md (a table: test RMSE [mm], images per second, wall time).

Example (the README's table):
  python scripts/perception_ablation.py --fixation 1.0 --modality depth --images 10000 --epochs 10
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import torch  # noqa: E402

from cartpole_perception.dataset import generate  # noqa: E402
from cartpole_perception.train import TrainConfig, train  # noqa: E402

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
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixation", type=float, default=1.0)
    ap.add_argument("--modality", choices=("depth", "rgb"), default="depth")
    ap.add_argument("--images", type=int, default=10000)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", nargs="+", choices=tuple(VARIANTS), default=list(VARIANTS))
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: all cores)")
    ap.add_argument("--data-dir", default=os.path.join(ROOT, "data", "perception"))
    ap.add_argument("--work-dir", default=os.path.join(ROOT, "runs", "perception_ablation"))
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "perception"))
    a = ap.parse_args(argv)
    if not 0 < a.fixation <= 1.0:
        ap.error("--fixation must be in (0, 1]")
    if a.threads:
        torch.set_num_threads(a.threads)
    data = os.path.join(a.data_dir, f"{a.modality}_l0_{a.fixation:.2f}_n{a.images}_seed{a.seed}")
    generate(data, a.fixation, a.modality, a.images, seed=a.seed)
    os.makedirs(a.out, exist_ok=True)
    store = os.path.join(a.out, "ablation.jsonl")
    done = {}
    if os.path.exists(store):
        for line in open(store):
            r = json.loads(line)
            done[(r["variant"], r["modality"], r["fixation"], r["images"], r["epochs"])] = r
    base = TrainConfig(epochs=a.epochs, batch_size=64, lr=1e-3, schedule="cosine", seed=a.seed)
    for name in a.variants:
        key = (name, a.modality, a.fixation, a.images, a.epochs)
        if key in done:
            continue
        cfg = TrainConfig(**{**base.__dict__, **VARIANTS[name]})
        out = os.path.join(a.work_dir, f"{a.modality}_l0_{a.fixation:.2f}_{name}_e{a.epochs}.pt")
        meta = train(data, out, cfg)
        row = {"variant": name, "modality": a.modality, "fixation": a.fixation, "images": a.images,
               "epochs": a.epochs, "changes": VARIANTS[name], "test_rmse_mm": meta["test_rmse_mm"],
               "train_time_s": meta["train_time_s"],
               "images_per_s": meta["image_passes"] / meta["train_time_s"],
               "final_train_rmse_mm": 1e3 * meta["curve"][-1]["train_mse"] ** 0.5,
               "threads": torch.get_num_threads()}
        print(json.dumps(row), flush=True)
        with open(store, "a") as f:
            f.write(json.dumps(row) + "\n")
        done[key] = row
    rows = sorted(done.values(), key=lambda r: (r["modality"], r["fixation"], r["images"], r["epochs"]))
    lines = ["| modality | l0 | images | epochs | variant | change from the base | test RMSE mm | "
             "train RMSE mm | images/s | threads | wall s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['modality']} | {r['fixation']:.1f} | {r['images']} | {r['epochs']} | {r['variant']} | "
                     f"{json.dumps(r['changes']) if r['changes'] else 'base'} | {r['test_rmse_mm']:.3f} | "
                     f"{r['final_train_rmse_mm']:.3f} | {r['images_per_s']:.0f} | {r.get('threads', '-')} | "
                     f"{r['train_time_s']:.0f} |")
    with open(os.path.join(a.out, "ablation.md"), "w") as f:
        f.write("Perception recipe ablation (scripts/perception_ablation.py): one dataset per row group "
                "(80/10/10 split), the same epochs, one change at a time. Base: ROI network "
                "(cnn.py), batch 64, Adam 1e-3, cosine decay to 1e-5. images/s is the throughput as "
                "measured, which depends on what else the machine ran: one-thread runs shared the two "
                "cores with other training runs, two-thread runs ran alone.\n\n" + "\n".join(lines) + "\n")
    print("\n".join(lines), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
