#!/usr/bin/env python3
"""Perception recipe ablation: one cell's dataset, one training budget, one change at a time.

Each variant is the base TrainConfig with the named fields changed; every variant trains on the
same generated dataset (same split) for the same number of epochs. Results go to
OUT/ablation.jsonl (a finished variant is skipped when rerun, so an interrupted ablation
resumes) and OUT/ablation.md (a table: test RMSE [mm], images per second, wall time).

The ablation is cartpole_perception/ablation.py.

Example (the README's table):
  python scripts/perception_ablation.py --fixation 1.0 --modality depth --images 10000 --epochs 10
"""
from __future__ import annotations

import argparse
import os
import sys

from cartpole_perception.ablation import VARIANTS, AblationSpec, run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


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
    try:
        spec = AblationSpec(fixation_m=a.fixation, modality=a.modality, images=a.images, epochs=a.epochs,
                            seed=a.seed, variants=a.variants)
    except ValueError as e:
        ap.error(str(e))
    return run(spec, a.data_dir, a.work_dir, a.out, threads=a.threads)


if __name__ == "__main__":
    sys.exit(main())
