#!/usr/bin/env python3
"""Train SAC policies on the perceived z history (paper Sec. 3.2, Appendix F), one cell or many.

A cell is a fixation l0 and a sensor (true | depth | rgb). The env (cartpole_control/
z_history_env.py) runs the project's sim and the shipped perception model for that cell, so the
policy trains on what the graph deploys. Appendix F: alpha = 0.2 (0.01 for RGB), tau = 0.005,
gamma = 0.99, lr = 3e-4, Adam, actor and critics 256-256 ReLU; reward 1 per step survived,
episodes of at most 500 steps; up to --max-episodes (paper: 10,000) and --steps env steps.
Two departures, both in cartpole_control/sac/networks.py: the actor reads the z history in a
standardized backward-difference basis (z_features.py: an invertible linear map, scales taken
on --scale-steps steps of random forces through the cell's perception), and the critics read
the sim's true state (asymmetric actor-critic; the deployed actor sees only z).

Early stopping: whenever the last 20 training episodes average >= --eval-trigger (450; at most
once per 20 episodes), the policy is evaluated deterministically on 20 episodes; at >= 490
training stops. (The stochastic training policy on a CNN's estimates rarely strings 20 full
episodes together although the deterministic one balances; the trigger was 495 before.) Runs resume: every
--checkpoint-every steps the model and replay buffer go to DATA/<cell>/ with the episode log
(episodes.csv: episode, env_steps, reward, wall_s); a rerun continues from there. The policy
ships to cartpole_control/policies/sac_<sensor>_l0_<l0>.zip with .json metadata (command,
seed, budget, steps and wall time used, evaluation) and a .png learning curve.

--transfer-from true ships the true-z policy of the same l0 for an image cell, evaluated with
that cell's CNN (no training): the policies trained on true z take the depth CNN's 0.3 mm error
(README, SAC).

The logic is cartpole_control/sac/training.py (this script parses the flags).

Long runs belong in the background:
  nohup python scripts/train_sac.py --fixations 1.0 --sensors true > logs/sac.log 2>&1 &

Examples:
  python scripts/train_sac.py --fixations 1.0 --sensors true --steps 100000
  python scripts/train_sac.py --fixations 1.0 0.9 --sensors true depth --steps 300000 --seed 1
  # the shipped RGB recipe (README, SAC: The force history on RGB)
  python scripts/train_sac.py --fixations 1.0 --sensors rgb --steps 30000 --batch-size 64 \
      --checkpoint-every 5000 --feature-window 32 --forces 50 --seed 0
"""
from __future__ import annotations

import argparse
import json
import os
import sys

# Copies of the package's constants (test/test_scripts_cli.py checks each against its source); the
# package is imported after parsing, so that --help needs neither torch nor stable-baselines3.
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_FORCES = 10  # cartpole_control.sac.policy.DEFAULT_FORCES
POLICY_DIR = os.path.join(ROOT, "cartpole_control", "policies")  # cartpole_control.sac.policy.POLICY_DIR
DATA_DIR = os.path.join(ROOT, "data", "sac")  # cartpole_control.sac.training.DATA_DIR
SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS
POLE_MODELS = ("point_mass", "uniform_rod")  # cartpole_sim.plant.model.POLE_MODELS


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    # cartpole_sim.cells.add_cell_arguments(ap), with help (test/test_scripts_cli.py checks they agree)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0], help="l0 [m]")
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=["true"],
                    help="the cells' observations: true z, or the shipped CNN's estimate from a depth or RGB "
                         "image (default: true)")
    ap.add_argument("--steps", type=int, default=200_000, help="env-step budget per cell")
    ap.add_argument("--max-episodes", type=int, default=10_000, help="paper: 10,000")
    ap.add_argument("--learning-starts", type=int, default=1000,
                    help="random-action env steps before SAC's first update (default: 1000)")
    ap.add_argument("--batch-size", type=int, default=256,
                    help="SAC minibatch (not in Appendix F; SB3's default 256; each update costs "
                         "about batch x 0.35 MFLOP, so 64 trains ~3x faster on a CPU)")
    ap.add_argument("--checkpoint-every", type=int, default=10_000,
                    help="env steps between checkpoints of the model and replay buffer (default: 10000)")
    ap.add_argument("--scale-steps", type=int, default=4000,
                    help="steps of random forces whose histories set the actor's feature scales")
    ap.add_argument("--eval-trigger", type=float, default=450.0,
                    help="mean of the last 20 training rewards at which the deterministic policy is evaluated "
                         "(20 episodes; training stops at >= 490)")
    ap.add_argument("--seed", type=int, default=0,
                    help="seed of the training; validation episodes come from seed + 10,000 (default: 0)")
    ap.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint")
    ap.add_argument("--critic", choices=("state", "z"), default="state",
                    help="what the critics read: the sim's state (shipped) or the z history (Appendix F; ablation)")
    ap.add_argument("--actor-input", choices=("differences", "raw"), default="differences",
                    help="the actor's input layer: the difference basis (shipped) or the raw history "
                         "divided by its spread (ablation)")
    ap.add_argument("--forces", type=int, default=DEFAULT_FORCES,
                    help="K: the actor also reads the last K forces it sent (0: the z history alone, "
                         "Appendix F; 10, the default: the shipped true-z and depth policies; 50: the "
                         "shipped RGB ones, README); a policy's .json names its observation ('z' or 'z+uK')")
    ap.add_argument("--feature-window", type=int, default=0,
                    help="W: the actor's newest-sample features are the derivatives of a cubic least-squares "
                         "fit to the newest W estimates (z_features.py; for noisy perception: 32 for the RGB "
                         "cells, README); 0 (default): stride-1 backward differences")
    ap.add_argument("--delay", type=int, default=0, metavar="PERIODS",
                    help="train for a pipeline this many control periods late (the controller node's `delay`; "
                         "each episode starts with that many steps of 0 N); the policy's name ends in _dD "
                         "(default 0)")
    ap.add_argument("--transfer-from", choices=SENSORS,
                    help="train nothing: ship that sensor's policy of the same l0 as this cell's, after "
                         "evaluating it with this cell's perception (the .json records both)")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default="point_mass",
                    help="the simulated pole: point_mass (the paper's theory, default) or uniform_rod "
                         "(what the paper's code simulated); a rod policy's name ends in _rod")
    ap.add_argument("--force-duty", type=float, default=1.0, metavar="D",
                    help="share of each 20 ms period the commanded force acts for, from its start: 1 holds it "
                         "(default, the project's plant); 0.2 is the paper's code's actuator, a fifth of the "
                         "impulse (docs/rod.md); in-process only (the graph's sim holds the force); the "
                         "policy's name ends in _dutyD")
    ap.add_argument("--select-best", type=int, default=0, metavar="K",
                    help="the paper's model selection: keep the K checkpoints with the best running reward "
                         "(mean of the last 100 training episodes, every 10 episodes; the paper's code: K = 20), "
                         "score them and the last policy on the same validation episodes, and ship the best "
                         "beside the last as <policy>_bestK (default 0: off)")
    ap.add_argument("--snapshot-every", type=int, default=0, metavar="N",
                    help="keep the policy every N env steps (kept across a resume) and ship them in "
                         "<policy>_snapshots/ with an index.json: SAC's samples axis in scripts/conjecture.py "
                         "--sac-snapshots (default 0: none)")
    ap.add_argument("--out-dir", default=POLICY_DIR,
                    help="where the policy, its metadata, log and curve go (default: the shipped ones); "
                         "an ablation's names end in _critic-z, _raw, _uK (K other than the sensor's "
                         "shipped one) and/or _rod")
    ap.add_argument("--data-dir", default=DATA_DIR,
                    help="where each run's checkpoints and episode log go, DATA/<cell>_seed<seed>.../ "
                         "(default: data/sac)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    from cartpole_control.sac.training import TrainingConfig, TrainingError, train_cells

    try:
        config = TrainingConfig.from_namespace(a)
    except ValueError as e:
        ap.error(str(e))
    if any(not 0 < f <= 1.0 for f in a.fixations):
        ap.error("fixations must be in (0, 1]")
    command = " ".join(["python", "scripts/train_sac.py"] + (argv if argv is not None else sys.argv[1:]))
    try:
        results = train_cells(a.fixations, a.sensors, config, command, a.transfer_from)
    except TrainingError as e:
        raise SystemExit(str(e)) from e
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
