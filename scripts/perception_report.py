#!/usr/bin/env python3
"""Perception report: the error of every shipped CNN as a control design needs it, beside the
paper's, and the inference time per image on this CPU.

For each shipped model (cartpole_perception/models/<modality>_l0_<l0>.pt):
- on --images fresh poses (uniform over |h| <= 0.6 m, |theta| <= 15 deg, a seed no training
  used): RMSE normalized by the range of z (the paper's metric: 0.03% depth, 0.25% RGB) and in
  mm, bias, worst case and 99th percentile of |error|, and the error's map over (h, theta)
  (error_maps.png: the mean error per bin, one panel per model);
- along --episodes closed-loop episodes of the shipped true-z H-infinity controller at that l0,
  every frame rendered and estimated (the controller acts on the true z): RMSE and bias on the
  poses a balancing loop visits, the error's autocorrelation (error_closed_loop.png) and the
  share of lags 1-50 inside white noise's 95% band (about 0.95 if the error is white, near 0 if
  it varies slowly with the state);
- inference time per image at batch 1 on one thread (median over the fresh poses) and on
  --threads thread counts (median of 300 repeats of one image).
Writes OUT/table.md, OUT/results.json and the two PNGs. With --json the last stdout line is
a JSON list of objects with fixation, modality, nrmse_percent, rmse_mm, infer_ms and the rest.

Example:
  python scripts/perception_report.py --json
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
import torch  # noqa: E402

from cartpole_perception.dataset import THETA_RANGE_RAD, X_RANGE_M  # noqa: E402
from cartpole_perception.error_analysis import (autocorrelation, error_map, error_stats,  # noqa: E402
                                                white_noise_fraction)
from cartpole_perception.estimator import FixationEstimator, model_path  # noqa: E402
from cartpole_perception.evaluation import (EVAL_SEED, closed_loop_errors, fresh_poses,  # noqa: E402
                                            infer_ms)

PAPER_NRMSE = {"depth": 0.03, "rgb": 0.25}
MAX_LAG = 50  # steps (1 s at 50 Hz)


def evaluate(modality: str, l0: float, n: int, episodes: int, threads: list[int]) -> tuple[dict, dict]:
    """(the report row, arrays for the figures) of one shipped model."""
    est = FixationEstimator(modality, l0)
    poses = fresh_poses(est, n)
    stats = error_stats(poses["z_hat"], poses["z"])
    row = {"fixation": l0, "modality": modality,
           "nrmse_percent": 100 * 1e-3 * stats["rmse_mm"] / float(np.ptp(poses["z"])), **stats,
           "infer_ms": 1e3 * float(np.median(poses["infer_s"])), "images": n,
           "paper_nrmse_percent": PAPER_NRMSE[modality]}
    figs = {"poses": poses}
    try:
        from cartpole_control.rollout import shipped_controller

        runs = closed_loop_errors(est, shipped_controller("hinf", "true", l0), episodes)
    except FileNotFoundError as e:
        print(f"perception_report: no closed-loop run for {modality} l0={l0}: {e}", file=sys.stderr)
        runs = []
    if runs:
        e = [1e3 * (r["z_hat"] - r["z"]) for r in runs]
        steps = int(sum(len(s) for s in e))
        rho = autocorrelation(e, MAX_LAG)
        cl = error_stats(np.concatenate([r["z_hat"] for r in runs]), np.concatenate([r["z"] for r in runs]))
        row["closed_loop"] = {"episodes": len(runs), "steps": steps, "rmse_mm": cl["rmse_mm"],
                              "bias_mm": cl["bias_mm"], "max_abs_mm": cl["max_abs_mm"],
                              "rho_lag1": float(rho[1]), "rho_lag10": float(rho[10]),
                              "white_fraction": white_noise_fraction(rho, steps)}
        figs["rho"], figs["steps"] = rho, steps
    image = _one_image(modality, l0)
    row["infer_ms_by_threads"] = {str(t): infer_ms(est, image, t) for t in threads}
    meta_path = os.path.splitext(model_path(modality, l0))[0] + ".json"
    meta = json.load(open(meta_path)) if os.path.exists(meta_path) else {}
    row.update({"train_test_rmse_mm": meta.get("test_rmse_mm"), "dataset_size": meta.get("dataset_size"),
                "epochs": meta.get("epochs_run"), "train_time_s": meta.get("train_time_s"),
                "arch": (meta.get("arch") or {}).get("name")})
    return row, figs


def _one_image(modality: str, l0: float):
    from cartpole_sim.camera import Camera, CameraConfig
    from cartpole_sim.physics import CartpoleWorld

    world, camera = CartpoleWorld(fixation_m=l0), Camera(CameraConfig())
    world.reset([0.1, 0.0, 0.05, 0.0])
    rgb, depth = camera.render(world.client)
    world.close()
    return depth if modality == "depth" else rgb


def plot_error_maps(rows: list[dict], figs: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mods = sorted({r["modality"] for r in rows})
    fixes = sorted({r["fixation"] for r in rows}, reverse=True)
    fig, axes = plt.subplots(len(mods), len(fixes), figsize=(3.2 * len(fixes), 2.8 * len(mods)),
                             squeeze=False, constrained_layout=True)
    h_edges = np.linspace(-X_RANGE_M, X_RANGE_M, 13)
    t_edges = np.degrees(np.linspace(-THETA_RANGE_RAD, THETA_RANGE_RAD, 11))
    for ax in axes.flat:
        ax.axis("off")
    for r, f in zip(rows, figs):
        ax = axes[mods.index(r["modality"]), fixes.index(r["fixation"])]
        ax.axis("on")
        p = f["poses"]
        e = 1e3 * (p["z_hat"] - p["z"])
        mean, _ = error_map(p["h"], np.degrees(p["theta"]), e, h_edges, t_edges)
        lim = max(float(np.nanmax(np.abs(mean))), 1e-6)
        im = ax.pcolormesh(t_edges, h_edges, mean, cmap="RdBu_r", vmin=-lim, vmax=lim)
        fig.colorbar(im, ax=ax, label="mean error [mm]")
        ax.set_title(f"{r['modality']} l0={r['fixation']:.1f}: RMSE {r['rmse_mm']:.2f} mm", fontsize=9)
        ax.set_xlabel("theta [deg]")
        ax.set_ylabel("h [m]")
    fig.suptitle("Perception error z_hat - z over the pose (fresh poses, mean per bin)")
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_closed_loop(rows: list[dict], figs: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mods = sorted({r["modality"] for r in rows})
    fig, axes = plt.subplots(1, len(mods), figsize=(5.5 * len(mods), 3.4), squeeze=False, constrained_layout=True)
    for ax, m in zip(axes[0], mods):
        band = None
        for r, f in zip(rows, figs):
            if r["modality"] == m and "rho" in f:
                ax.plot(np.arange(MAX_LAG + 1), f["rho"], label=f"l0={r['fixation']:.1f}")
                band = 1.96 / np.sqrt(f["steps"])
        if band is not None:
            ax.axhspan(-band, band, color="grey", alpha=0.3, label="white noise 95%")
        ax.set_xlabel("lag [steps of 20 ms]")
        ax.set_ylabel("autocorrelation of the error")
        ax.set_title(f"{m}: error along true-z H-infinity episodes")
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def table(rows: list[dict], threads: list[int]) -> str:
    extra = [t for t in threads if t != 1]
    lines = ["| l0 | modality | nRMSE % | paper | RMSE mm | bias mm | max mm | closed-loop RMSE mm | "
             "lag-1 rho | white share | infer ms (1 thread) | "
             + "".join(f"infer ms ({t} threads) | " for t in extra) + "train images x epochs, min |",
             "|---|---|---|---|---|---|---|---|---|---|---|" + "---|" * len(extra) + "---|"]
    for r in rows:
        cl = r.get("closed_loop")
        cl_cells = (f"{cl['rmse_mm']:.2f} | {cl['rho_lag1']:.2f} | {cl['white_fraction']:.2f}" if cl
                    else "- | - | -")
        minutes = f"{r['train_time_s'] / 60:.0f}" if r.get("train_time_s") else "-"
        lines.append(f"| {r['fixation']:.1f} | {r['modality']} | {r['nrmse_percent']:.3f} | {r['paper_nrmse_percent']} | "
                     f"{r['rmse_mm']:.2f} | {r['bias_mm']:+.2f} | {r['max_abs_mm']:.1f} | {cl_cells} | "
                     f"{r['infer_ms']:.2f} | " + "".join(f"{r['infer_ms_by_threads'][str(t)]:.2f} | " for t in extra)
                     + f"{r['dataset_size']} x {r['epochs']}, {minutes} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7])
    ap.add_argument("--modalities", nargs="+", choices=("depth", "rgb"), default=["depth", "rgb"])
    ap.add_argument("--images", type=int, default=2000, help="fresh evaluation poses per model")
    ap.add_argument("--episodes", type=int, default=4, help="closed-loop true-z H-infinity episodes per model")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                    help="also time inference on these torch thread counts (the node uses 1)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "perception"),
                    help="writes table.md, results.json, error_maps.png, error_closed_loop.png here")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.images < 10:
        ap.error("--images must be >= 10")
    if a.episodes < 0 or any(t < 1 for t in a.threads):
        ap.error("--episodes must be >= 0 and --threads >= 1")
    torch.set_num_threads(1)
    rows, figs = [], []
    for f in a.fixations:
        for m in a.modalities:
            if not os.path.exists(model_path(m, f)):
                print(f"perception_report: no model {model_path(m, f)}; skipped", file=sys.stderr)
                continue
            row, fig = evaluate(m, f, a.images, a.episodes, a.threads)
            rows.append(row)
            figs.append(fig)
            print(f"{m} l0={f}: RMSE {row['rmse_mm']:.3f} mm, bias {row['bias_mm']:+.3f} mm, "
                  f"max {row['max_abs_mm']:.2f} mm, {row['infer_ms']:.2f} ms", file=sys.stderr)
    if not rows:
        print("perception_report: no shipped model found", file=sys.stderr)
        return 2
    text = table(rows, a.threads)
    print(text, file=sys.stderr)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "table.md"), "w") as fh:
        fh.write(f"Fixation-depth error of the shipped CNNs on {a.images} fresh poses per model "
                 f"(seed {EVAL_SEED}) and along {a.episodes} closed-loop true-z H-infinity episodes; "
                 f"inference at batch 1. Written by `scripts/perception_report.py`.\n\n" + text + "\n")
    with open(os.path.join(a.out, "results.json"), "w") as fh:
        json.dump(rows, fh, indent=1)
    plot_error_maps(rows, figs, os.path.join(a.out, "error_maps.png"))
    if any("rho" in f for f in figs):
        plot_closed_loop(rows, figs, os.path.join(a.out, "error_closed_loop.png"))
    if a.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
