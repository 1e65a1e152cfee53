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

The report is cartpole_sim/experiments/perception_report.py.

Example:
  python scripts/perception_report.py --json
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7],
                    help="l0 [m] of the shipped models to report (default: 1.0 0.9 0.8 0.7)")
    ap.add_argument("--modalities", nargs="+", choices=("depth", "rgb"), default=["depth", "rgb"],
                    help="the shipped models' images (default: both)")
    ap.add_argument("--images", type=int, default=2000, help="fresh evaluation poses per model")
    ap.add_argument("--episodes", type=int, default=4, help="closed-loop true-z H-infinity episodes per model")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                    help="also time inference on these torch thread counts (the node uses 1)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "perception"),
                    help="writes table.md, results.json, error_maps.png, error_closed_loop.png here")
    ap.add_argument("--json", action="store_true",
                    help="end with one JSON line: the list of rows (fixation, modality, nrmse_percent, rmse_mm, "
                         "infer_ms, ...)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    from cartpole_sim.experiments.perception_report import ReportSpec, run  # after parsing: it imports torch and PyBullet

    try:
        spec = ReportSpec(fixations=a.fixations, modalities=a.modalities, images=a.images, episodes=a.episodes,
                          threads=a.threads)
    except ValueError as e:
        ap.error(str(e))
    return run(spec, a.out, json_line=a.json)


if __name__ == "__main__":
    sys.exit(main())
