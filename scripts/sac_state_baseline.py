#!/usr/bin/env python3
"""SAC on the full state: the reference that shows what observing only z costs the learner.

Trains stable-baselines3's SAC with the same settings as scripts/train_sac.py (Appendix F:
alpha 0.2, tau 0.005, gamma 0.99, lr 3e-4, 256-256 ReLU; --batch-size) on the project's
Gymnasium env with observation = the true state (h, h', theta, theta'), instead of the z
history, for --steps env steps; then evaluates the deterministic policy on --eval-episodes
episodes from a seed it never trained on. Nothing ships: the log goes to OUT/episodes.csv and
the last stdout line is a JSON object with the training curve (mean reward per 5,000 steps)
and the evaluation. Compare with the z-history curves of cartpole_control/policies/*.png.
The logic is cartpole_control/sac/state_baseline.py.

Example:
  python scripts/sac_state_baseline.py --fixation 1.0 --steps 20000
"""
from __future__ import annotations

import argparse
import json
import os
import sys

# cartpole_control.sac.state_baseline.OUT_DIR (test/test_scripts_cli.py checks the copy); the package
# is imported after parsing, so that --help needs neither torch nor stable-baselines3
OUT_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "sac_state")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixation", type=float, default=1.0,
                    help="l0 (only the episode's geometry: the state is seen whole)")
    ap.add_argument("--steps", type=int, default=20_000, help="env steps of training (default: 20000)")
    ap.add_argument("--batch-size", type=int, default=64, help="SAC minibatch (default: 64)")
    ap.add_argument("--eval-episodes", type=int, default=20,
                    help="deterministic evaluation episodes, from seed + 10,000 (default: 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the training (default: 0)")
    ap.add_argument("--out", default=OUT_DIR, help="where episodes.csv goes (default: data/sac_state)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    from cartpole_control.sac.state_baseline import check_budget, train_state_baseline

    try:
        check_budget(a.steps, a.eval_episodes)
    except ValueError as e:
        ap.error(str(e))
    print(json.dumps(train_state_baseline(a.fixation, a.steps, a.batch_size, a.eval_episodes, a.seed, a.out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
