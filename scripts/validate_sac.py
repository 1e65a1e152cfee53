#!/usr/bin/env python3
"""Score SAC policy files on a cell's validation episodes, as train_sac.py scores a run.

Each POLICY (.zip from train_sac.py) runs deterministically, as the sac node runs it, on
--episodes episodes of the cell's sim and perception (true z, or the shipped depth / RGB CNN
on rendered images) from the validation stream train_sac.py uses (seed + 10,000, never trained
on, never a sweep seed; cartpole_control/sac_training.Validation). Every policy plays the same
episodes. Prints one JSON line per policy: {policy, sensor, fixation, episodes, mean_reward,
stderr, success_rate, p25, p50, p75}. The README's SAC section used it to choose between the
RGB policies of a cell on 100 episodes, where train_sac.py's own evaluation plays 20.

Example:
  python scripts/validate_sac.py --sensor rgb --fixation 1.0 --episodes 100 \\
      cartpole_control/policies/sac_rgb_l0_1.00.zip
"""
from __future__ import annotations

import argparse
import json
import os
import sys


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policies", nargs="+", metavar="POLICY", help="SAC policy .zip files")
    ap.add_argument("--sensor", choices=["true", "depth", "rgb"], required=True,
                    help="the cell's observation: true z, or the shipped depth / RGB CNN's estimate")
    ap.add_argument("--fixation", type=float, required=True, help="l0 [m] of the cell's sim and CNN")
    ap.add_argument("--episodes", type=int, default=100,
                    help="validation episodes per policy, the same for every policy (default: 100)")
    ap.add_argument("--seed", type=int, default=0, help="the training seed whose validation stream is played")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {a.episodes}")
    missing = [p for p in a.policies if not os.path.exists(p)]
    if missing:
        ap.error(f"no such policy: {', '.join(missing)}")

    import torch

    from cartpole_control.sac.policy import SacController
    from cartpole_control.sac.training import Validation

    torch.set_num_threads(1)
    for path in a.policies:
        with Validation(a.sensor, a.fixation, seed=a.seed, episodes=a.episodes) as validation:
            score = validation(SacController.load(path))
        print(json.dumps({"policy": path, "sensor": a.sensor, "fixation": a.fixation, **score}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
