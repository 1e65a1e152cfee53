#!/usr/bin/env python3
"""Perception recipe ablation: one cell's dataset, one training budget, one change at a time.

Each variant is the base TrainConfig with the named fields changed; every variant trains on the
same generated dataset (same split) for the same number of epochs. Results go to
OUT/ablation.jsonl (a finished variant is skipped when rerun, so an interrupted ablation
resumes) and OUT/ablation.md (a table: test RMSE [mm], images per second, wall time).

The ablation is cartpole_perception/ablation.py.

Examples:
  # the README's table
  python scripts/perception_ablation.py --fixation 1.0 --modality depth --images 10000 --epochs 10
  # the RGB study's one-change rows (reports/perception/rgb_study.md; scripts/rgb_study.py)
  python scripts/perception_ablation.py --fixation 1.0 --modality rgb --images 10000 --epochs 20 \
      --variants roi_batch32_onecycle_3e-3 shipped_luma shipped_bn shipped_wide shipped_huber shipped_lr1e-3
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# the names of cartpole_perception.ablation.VARIANTS, in its order (test/test_scripts_cli.py checks
# the copy); the package is imported after parsing, so that --help needs no torch
VARIANTS = ("paper_code", "roi", "roi_batch256", "roi_onecycle_3e-3", "roi_batch32", "roi_batch128_onecycle_3e-3",
            "roi_batch32_onecycle_3e-3", "roi_batch16_onecycle_2e-3", "paper_code_batch32_onecycle_3e-3",
            "shipped_luma", "shipped_bn", "shipped_wide", "shipped_huber", "shipped_lr1e-3",
            "shipped_photometric", "shipped_bn_huber")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixation", type=float, default=1.0, help="l0 [m] of the cell (default: 1.0)")
    ap.add_argument("--modality", choices=("depth", "rgb"), default="depth",
                    help="the cell's image (default: depth)")
    ap.add_argument("--images", type=int, default=10000,
                    help="size of the cell's generated dataset, split 80/10/10 (default: 10000)")
    ap.add_argument("--epochs", type=int, default=10, help="training epochs of every variant (default: 10)")
    ap.add_argument("--seed", type=int, default=0,
                    help="seed of the dataset's poses and of every variant's training (default: 0)")
    ap.add_argument("--variants", nargs="+", choices=tuple(VARIANTS), default=list(VARIANTS),
                    help="the variants to train (cartpole_perception/ablation.py's VARIANTS; default: all)")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: all cores)")
    ap.add_argument("--data-dir", default=os.path.join(ROOT, "data", "perception"),
                    help="where the dataset is generated, DATA_DIR/<cell>_n<images>_seed<seed> "
                         "(default: data/perception)")
    ap.add_argument("--work-dir", default=os.path.join(ROOT, "runs", "perception_ablation"),
                    help="where the variants' models go, WORK_DIR/<cell>_<variant>_e<epochs>.pt "
                         "(default: runs/perception_ablation)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "perception"),
                    help="where ablation.jsonl and ablation.md go (default: reports/perception)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    from cartpole_perception.ablation import AblationSpec, run

    try:
        spec = AblationSpec(fixation_m=a.fixation, modality=a.modality, images=a.images, epochs=a.epochs,
                            seed=a.seed, variants=a.variants)
    except ValueError as e:
        ap.error(str(e))
    return run(spec, a.data_dir, a.work_dir, a.out, threads=a.threads)


if __name__ == "__main__":
    sys.exit(main())
