#!/usr/bin/env python3
"""SAC on the full state: the reference that shows what observing only z costs the learner.

Trains stable-baselines3's SAC with the same settings as scripts/train_sac.py (Appendix F:
alpha 0.2, tau 0.005, gamma 0.99, lr 3e-4, 256-256 ReLU; --batch-size) on the project's
Gymnasium env with observation = the true state (h, h', theta, theta'), instead of the z
history, for --steps env steps; then evaluates the deterministic policy on --eval-episodes
episodes from a seed it never trained on. Nothing ships: the log goes to OUT/episodes.csv and
the last stdout line is a JSON object with the training curve (mean reward per 5,000 steps)
and the evaluation. Compare with the z-history curves of cartpole_control/policies/*.png.
The logic is cartpole_control/sac_state_baseline.py.

Example:
  python scripts/sac_state_baseline.py --fixation 1.0 --steps 20000
"""
from __future__ import annotations

import argparse
import json
import sys

from cartpole_control.sac_state_baseline import OUT_DIR, check_budget, train_state_baseline


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixation", type=float, default=1.0,
                    help="l0 (only the episode's geometry: the state is seen whole)")
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--eval-episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=OUT_DIR)
    a = ap.parse_args(argv)
    try:
        check_budget(a.steps, a.eval_episodes)
    except ValueError as e:
        ap.error(str(e))
    print(json.dumps(train_state_baseline(a.fixation, a.steps, a.batch_size, a.eval_episodes, a.seed, a.out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
