#!/usr/bin/env python3
"""What limits RGB perception (issue 32, item 1): reports/perception/rgb_study.{md,json,png}.

Measures the renderer's information floor per l0 (runs of identical RGB images along lines of
cart positions: the RMSE no estimator can beat; cached in OUT/rgb_floor.jsonl), reads the RGB
rows of the perception ablation at --fixation (scripts/perception_ablation.py: one change of the
shipped recipe at a time on one dataset, and the recipe on more data or epochs), maps the error
over (h, theta) of the base and the best change, and writes the report with a two-sentence
conclusion generated from the numbers. The study is cartpole_sim/experiments/rgb_study.py.

Examples:
  # the one-change rows first (about 3 minutes a variant on 2 cores), then the report
  python scripts/perception_ablation.py --fixation 1.0 --modality rgb --images 10000 --epochs 20 \\
      --variants roi_batch32_onecycle_3e-3 shipped_luma shipped_bn shipped_wide shipped_huber shipped_lr1e-3
  python scripts/rgb_study.py
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7],
                    help="l0 [m] of the floors (default: 1.0 0.9 0.8 0.7)")
    ap.add_argument("--lines", type=int, default=20,
                    help="lines of cart positions per l0 for the floor (2,401 renders each, ~4 s)")
    ap.add_argument("--fixation", type=float, default=1.0,
                    help="l0 [m] of the ablation rows and error maps (default: 1.0)")
    ap.add_argument("--no-maps", action="store_true", help="skip the error maps (they need the ablation's models)")
    ap.add_argument("--ablation", default=os.path.join(ROOT, "reports", "perception", "ablation.jsonl"),
                    help="the perception ablation's rows (default: reports/perception/ablation.jsonl)")
    ap.add_argument("--work-dir", default=os.path.join(ROOT, "runs", "perception_ablation"),
                    help="the ablation's models (default: runs/perception_ablation)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "perception"),
                    help="where rgb_study.{md,json,png} go; holds results.json (default: reports/perception)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.lines < 1 or not all(0 < f <= 1 for f in [*a.fixations, a.fixation]):
        ap.error("--lines must be >= 1 and every l0 in (0, 1]")
    from cartpole_sim.experiments.rgb_study import run

    out = run(a.out, "python scripts/rgb_study.py" + "".join(f" {x}" for x in (argv if argv is not None else sys.argv[1:])),
              a.fixations, a.lines, a.fixation, a.ablation, a.work_dir, maps=not a.no_maps)
    print(out["conclusion"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
