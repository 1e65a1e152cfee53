#!/usr/bin/env python3
"""Perception report: normalized RMSE of z per fixation and modality beside the paper's, and
the inference time per image on this CPU.

For each shipped model (cartpole_perception/models/<modality>_l0_<l0>.pt) the RMSE is measured
on a fresh set of --images poses rendered with a seed the training never used (uniform over
|h| <= 0.6 m, |theta| <= 15 deg), normalized by the range of z over that set (the paper's
metric; paper: 0.03% depth, 0.25% RGB), and also in millimetres. Inference time is per image
at batch 1 on one thread after a warm-up (median over the set), and on --threads thread
counts (median of 300 repeats of one image). The training metadata's
test-split figures are shown beside. With --json the last stdout line is a JSON list of
objects with fixation, modality, nrmse_percent, rmse_mm, infer_ms.

Example:
  python scripts/perception_report.py --json
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
import torch  # noqa: E402

from cartpole_perception.dataset import THETA_RANGE_RAD, X_RANGE_M  # noqa: E402
from cartpole_perception.estimator import FixationEstimator, model_path  # noqa: E402
from cartpole_sim.camera import Camera, CameraConfig  # noqa: E402
from cartpole_sim.fixation import fixation_depth  # noqa: E402
from cartpole_sim.physics import CartpoleWorld  # noqa: E402

PAPER_NRMSE = {"depth": 0.03, "rgb": 0.25}
EVAL_SEED = 987654  # not a training seed


def infer_ms(est: FixationEstimator, image, threads: int, repeats: int = 300) -> float:
    """Median time [ms] of one batch-1 inference on `threads` torch threads, after warm-up."""
    torch.set_num_threads(threads)
    for _ in range(20):
        est.from_image(image)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        est.from_image(image)
        times.append(time.perf_counter() - t0)
    torch.set_num_threads(1)
    return 1e3 * float(np.median(times))


def evaluate(modality: str, l0: float, n: int, threads: list[int]) -> dict:
    est = FixationEstimator(modality, l0)
    world, camera = CartpoleWorld(fixation_m=l0), Camera(CameraConfig())
    rng = np.random.default_rng([EVAL_SEED, int(round(l0 * 100))])
    xs, ths = rng.uniform(-X_RANGE_M, X_RANGE_M, n), rng.uniform(-THETA_RANGE_RAD, THETA_RANGE_RAD, n)
    truth, pred, times = [], [], []
    for i, (x, th) in enumerate(zip(xs, ths)):
        world.reset([x, 0.0, th, 0.0])
        rgb, depth = camera.render(world.client)
        image = depth if modality == "depth" else rgb
        if i == 0:
            for _ in range(5):
                est.from_image(image)  # warm-up
        t0 = time.perf_counter()
        pred.append(est.from_image(image))
        times.append(time.perf_counter() - t0)
        truth.append(fixation_depth(x, th, l0))
    by_threads = {str(t): infer_ms(est, image, t) for t in threads}
    world.close()
    truth, pred = np.array(truth), np.array(pred)
    rmse = float(np.sqrt(np.mean((pred - truth) ** 2)))
    meta_path = os.path.splitext(model_path(modality, l0))[0] + ".json"
    meta = json.load(open(meta_path)) if os.path.exists(meta_path) else {}
    return {"fixation": l0, "modality": modality, "nrmse_percent": 100 * rmse / float(np.ptp(truth)),
            "rmse_mm": 1e3 * rmse, "bias_mm": 1e3 * float(np.mean(pred - truth)),
            "infer_ms": 1e3 * float(np.median(times)), "infer_ms_by_threads": by_threads, "images": n,
            "train_test_nrmse_percent": meta.get("test_nrmse_percent"),
            "dataset_size": meta.get("dataset_size"), "epochs": meta.get("epochs_run"),
            "paper_nrmse_percent": PAPER_NRMSE[modality]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7])
    ap.add_argument("--modalities", nargs="+", choices=("depth", "rgb"), default=["depth", "rgb"])
    ap.add_argument("--images", type=int, default=500, help="fresh evaluation poses per model")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                    help="also time inference on these torch thread counts (the node uses 1)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "perception"),
                    help="writes table.md and results.json here")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.images < 10:
        ap.error("--images must be >= 10")
    torch.set_num_threads(1)
    rows = []
    for f in a.fixations:
        for m in a.modalities:
            if not os.path.exists(model_path(m, f)):
                print(f"perception_report: no model {model_path(m, f)}; skipped", file=sys.stderr)
                continue
            rows.append(evaluate(m, f, a.images, a.threads))
    lines = ["| l0 | modality | nRMSE % (ours) | paper | RMSE mm | bias mm | infer ms (1 thread) | "
             + " | ".join(f"infer ms ({t} threads)" for t in a.threads if t != 1) + " | train images x epochs |",
             "|---|---|---|---|---|---|---|" + "---|" * len([t for t in a.threads if t != 1]) + "---|"]
    for r in rows:
        lines.append(f"| {r['fixation']:.1f} | {r['modality']} | {r['nrmse_percent']:.3f} | {r['paper_nrmse_percent']} | "
                     f"{r['rmse_mm']:.1f} | {r['bias_mm']:+.1f} | {r['infer_ms']:.2f} | "
                     + "".join(f"{r['infer_ms_by_threads'][str(t)]:.2f} | " for t in a.threads if t != 1)
                     + f"{r['dataset_size']} x {r['epochs']} |")
    table = "\n".join(lines)
    print(table, file=sys.stderr)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "table.md"), "w") as fh:
        fh.write(f"Fixation-depth error of the shipped CNNs on {a.images} fresh poses per model "
                 f"(seed {EVAL_SEED}); inference at batch 1, one thread.\n\n" + table + "\n")
    with open(os.path.join(a.out, "results.json"), "w") as fh:
        json.dump(rows, fh, indent=1)
    if a.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
