"""Perception report: the error of every shipped CNN as a control design needs it, beside the
paper's, and the inference time per image on this CPU.

For each shipped model (cartpole_perception/models/<modality>_l0_<l0>.pt), ``evaluate`` gives
one row: on fresh poses (cartpole_perception/evaluation.py) the RMSE normalized by the range of
z (the paper's metric) and in mm, bias, worst case and 99th percentile of |error|; along
closed-loop episodes of the shipped true-z H-infinity controller, RMSE, bias and the error's
autocorrelation with the share of lags 1..MAX_LAG inside white noise's 95% band; inference time
per image at batch 1 on one thread and on other thread counts; and the model's training
metadata. ``run`` evaluates every shipped model of a ``ReportSpec`` and writes table.md,
results.json, error_maps.png and error_closed_loop.png (cartpole_sim/experiments/perception_figures.py).
scripts/perception_report.py is its command line; no ROS.
"""
from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from cartpole_perception.error_analysis import autocorrelation, error_stats, white_noise_fraction
from cartpole_perception.estimator import FixationEstimator, model_path
from cartpole_perception.evaluation import EVAL_SEED, closed_loop_errors, fresh_poses, infer_ms
from cartpole_sim.experiments.perception_figures import plot_closed_loop, plot_error_maps

PAPER_NRMSE = {"depth": 0.03, "rgb": 0.25}  # percent of the range of z (Sec. 3.2)
MAX_LAG = 50  # steps (1 s at 50 Hz)
TIMING_POSE = [0.1, 0.0, 0.05, 0.0]  # the state [m, m/s, rad, rad/s] whose image is timed per thread count


@dataclass
class ReportSpec:
    """The models and measurements of one report (the flags of scripts/perception_report.py)."""

    fixations: list[float] = field(default_factory=lambda: [1.0, 0.9, 0.8, 0.7])
    modalities: list[str] = field(default_factory=lambda: ["depth", "rgb"])
    images: int = 2000  # fresh evaluation poses per model
    episodes: int = 4  # closed-loop true-z H-infinity episodes per model
    threads: list[int] = field(default_factory=lambda: [1, 2])  # torch thread counts timed

    def __post_init__(self) -> None:
        if self.images < 10:
            raise ValueError("--images must be >= 10")
        if self.episodes < 0 or any(t < 1 for t in self.threads):
            raise ValueError("--episodes must be >= 0 and --threads >= 1")


def pose_row(est: FixationEstimator, n: int) -> tuple[dict, dict]:
    """(error statistics [mm] and nrmse_percent, infer_ms, images; the poses) on n fresh poses."""
    poses = fresh_poses(est, n)
    stats = error_stats(poses["z_hat"], poses["z"])
    row = {"nrmse_percent": 100 * 1e-3 * stats["rmse_mm"] / float(np.ptp(poses["z"])), **stats,
           "infer_ms": 1e3 * float(np.median(poses["infer_s"])), "images": n}
    return row, poses


def closed_loop_row(runs: list[dict]) -> tuple[dict, np.ndarray, int]:
    """(the closed_loop entry of a row, the autocorrelation rho[0..MAX_LAG], the steps) of the
    episodes closed_loop_errors returned (each with arrays z, z_hat [m])."""
    e = [1e3 * (r["z_hat"] - r["z"]) for r in runs]
    steps = int(sum(len(s) for s in e))
    rho = autocorrelation(e, MAX_LAG)
    cl = error_stats(np.concatenate([r["z_hat"] for r in runs]), np.concatenate([r["z"] for r in runs]))
    return ({"episodes": len(runs), "steps": steps, "rmse_mm": cl["rmse_mm"], "bias_mm": cl["bias_mm"],
             "max_abs_mm": cl["max_abs_mm"], "rho_lag1": float(rho[1]), "rho_lag10": float(rho[10]),
             "white_fraction": white_noise_fraction(rho, steps)}, rho, steps)


def training_meta(modality: str, fixation_m: float) -> dict:
    """What the model's .json metadata says of its training (None where it says nothing)."""
    meta_path = os.path.splitext(model_path(modality, fixation_m))[0] + ".json"
    meta = {}
    if os.path.exists(meta_path):
        with open(meta_path) as f:
            meta = json.load(f)
    return {"train_test_rmse_mm": meta.get("test_rmse_mm"), "dataset_size": meta.get("dataset_size"),
            "epochs": meta.get("epochs_run"), "train_time_s": meta.get("train_time_s"),
            "arch": (meta.get("arch") or {}).get("name")}


def timing_image(modality: str, fixation_m: float) -> np.ndarray:
    """The camera's image (depth or RGB) of the cartpole at TIMING_POSE."""
    from cartpole_sim.plant.camera import Camera, CameraConfig
    from cartpole_sim.plant.physics import CartpoleWorld

    world, camera = CartpoleWorld(fixation_m=fixation_m), Camera(CameraConfig())
    world.reset(TIMING_POSE)
    rgb, depth = camera.render(world.client)
    world.close()
    return depth if modality == "depth" else rgb


def evaluate(modality: str, fixation_m: float, n: int, episodes: int, threads: list[int]) -> tuple[dict, dict]:
    """(the report row, arrays for the figures: poses and, after closed-loop episodes, rho and
    steps) of one shipped model."""
    from cartpole_control.studies.shipped_controllers import shipped_controller

    est = FixationEstimator(modality, fixation_m)
    stats, poses = pose_row(est, n)
    row = {"fixation": fixation_m, "modality": modality, **stats, "paper_nrmse_percent": PAPER_NRMSE[modality]}
    figs = {"poses": poses}
    try:
        runs = closed_loop_errors(est, shipped_controller("hinf", "true", fixation_m), episodes)
    except FileNotFoundError as e:
        print(f"perception_report: no closed-loop run for {modality} l0={fixation_m}: {e}", file=sys.stderr)
        runs = []
    if runs:
        row["closed_loop"], figs["rho"], figs["steps"] = closed_loop_row(runs)
    image = timing_image(modality, fixation_m)
    row["infer_ms_by_threads"] = {str(t): infer_ms(est, image, t) for t in threads}
    row.update(training_meta(modality, fixation_m))
    return row, figs


def table(rows: list[dict], threads: list[int]) -> str:
    """table.md's table: a line per row, an inference column per thread count beyond one."""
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


def write_report(rows: list[dict], figs: list[dict], spec: ReportSpec, out_dir: str) -> str:
    """table.md (a caption and the table), results.json and the figures in out_dir; the table."""
    text = table(rows, spec.threads)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "table.md"), "w") as fh:
        fh.write(f"Fixation-depth error of the shipped CNNs on {spec.images} fresh poses per model "
                 f"(seed {EVAL_SEED}) and along {spec.episodes} closed-loop true-z H-infinity episodes; "
                 f"inference at batch 1. Written by `scripts/perception_report.py`.\n\n" + text + "\n")
    with open(os.path.join(out_dir, "results.json"), "w") as fh:
        json.dump(rows, fh, indent=1)
    plot_error_maps(rows, figs, os.path.join(out_dir, "error_maps.png"))
    if any("rho" in f for f in figs):
        plot_closed_loop(rows, figs, os.path.join(out_dir, "error_closed_loop.png"))
    return text


def run(spec: ReportSpec, out_dir: str, json_line: bool = False) -> int:
    """Evaluate every shipped model of spec (one torch thread; a missing model is skipped),
    write the report to out_dir, print the table to stderr and, with json_line, the rows as the
    last stdout line. Returns 0, or 2 when no model of spec ships."""
    import torch

    torch.set_num_threads(1)
    rows, figs = [], []
    for f in spec.fixations:
        for m in spec.modalities:
            if not os.path.exists(model_path(m, f)):
                print(f"perception_report: no model {model_path(m, f)}; skipped", file=sys.stderr)
                continue
            row, fig = evaluate(m, f, spec.images, spec.episodes, spec.threads)
            rows.append(row)
            figs.append(fig)
            print(f"{m} l0={f}: RMSE {row['rmse_mm']:.3f} mm, bias {row['bias_mm']:+.3f} mm, "
                  f"max {row['max_abs_mm']:.2f} mm, {row['infer_ms']:.2f} ms", file=sys.stderr)
    if not rows:
        print("perception_report: no shipped model found", file=sys.stderr)
        return 2
    text = write_report(rows, figs, spec, out_dir)
    print(text, file=sys.stderr)
    if json_line:
        print(json.dumps(rows))
    return 0
