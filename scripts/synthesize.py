#!/usr/bin/env python3
"""Synthesize, check and ship H-infinity controllers from recorded bags (Appendix C and D).

For each cell (fixation l0, sensor) and identification method: identify --datasets models on
random budgets of --samples samples from bags/sysid/<sensor>_l0_<l0>/ (scripts/collect_sysid.py),
synthesize a discrete-time H-infinity controller on each (bounded time, SLICOT SB10DD with
gamma bisection), check it (internally stable with the model and with the true ZOH
linearization), score it in the sim with that sensor's perception (mean reward over
--eval-episodes episodes from the paper's initial states, seed 12345, not a sweep seed), and
ship the dataset of median score to cartpole_control/controllers/hinf_<method>_<sensor>_l0_<l0>.json
with its model, gamma, ||T||_inf (true plant), the Theorem 1 bound, its maximum stabilized
initial angle (bisection), the scores of all datasets and the command.

epsilon (the control-effort weight) is chosen as in the paper, by cross-validation at l0 = 1.0
and then kept for every fixation: with --epsilon auto, per sensor, the value of --epsilon-grid
with the best mean reward, averaged over the --methods' models of l0 = 1.0 data (written to
controllers/epsilon.json). The paper's values were 5e-3 (true z) and 1e-6 (depth, RGB).
With --noise-weight auto the output-noise weight nu (hinf_synthesis.py; Appendix C's is 1) is
cross-validated jointly with epsilon over --epsilon-grid x --noise-weight-grid, the same way:
what a perception's error costs the loop is measured in the sim with that perception.
The steps are cartpole_control/synthesis/shipping.py and weight_selection.py; without the bags of a cell
the script exits 2 naming the scripts/collect_sysid.py command that records them.

Examples:
  python scripts/synthesize.py --fixations 1.0 --sensors true
  python scripts/synthesize.py --fixations 1.0 0.9 0.8 0.7 --sensors true depth rgb --epsilon auto
  python scripts/synthesize.py --fixations 1.0 0.9 0.8 0.7 --sensors true --pole-model uniform_rod \
      --methods fullstate arxhk n4sid --epsilon auto
"""
from __future__ import annotations

import argparse
import json
import os
import sys

# Copies of the package's constants (test/test_scripts_cli.py checks each against its source); the
# package is imported after parsing, so that --help needs neither python-control nor torch.
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SYSID_ROOT = os.path.join(ROOT, "bags", "sysid")  # cartpole_control.sysid.cell_data.SYSID_ROOT
METHODS = ("fullstate", "arxhk", "n4sid")  # cartpole_control.synthesis.design.METHODS
CONTROLLER_DIR = os.path.join(ROOT, "cartpole_control", "controllers")  # cartpole_control.synthesis.hinf.CONTROLLER_DIR
VARIANTS = ("okid", "appendix_b", "integrators")  # cartpole_control.sysid.arxhk.VARIANTS; the first is the default
EPSILON_GRID = (1e-6, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)  # cartpole_control.synthesis.weight_selection.EPSILON_GRID
NOISE_WEIGHT_GRID = (1.0, 10.0, 100.0)  # cartpole_control.synthesis.weight_selection.NOISE_WEIGHT_GRID
SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS
POLE_MODELS = ("point_mass", "uniform_rod")  # cartpole_sim.plant.model.POLE_MODELS


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    # cartpole_sim.cells.add_cell_arguments(ap), with help (test/test_scripts_cli.py checks they agree)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0], help="l0 [m]")
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=["true"],
                    help="the cells' observations: true z, or the shipped CNN's estimate from a depth or RGB "
                         "image (default: true)")
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=["arxhk"],
                    help="identification methods; one controller ships per method and cell (default: arxhk)")
    ap.add_argument("--samples", type=int, default=20000, help="identification budget (paper: up to 20,000)")
    ap.add_argument("--datasets", type=int, default=7, help="random datasets; the median one ships")
    ap.add_argument("--epsilon", default="auto", help="'auto', 'paper' or a number")
    ap.add_argument("--epsilon-grid", type=float, nargs="+", default=list(EPSILON_GRID),
                    help="--epsilon auto: the values cross-validated (default: 1e-6 1e-4 1e-3 3e-3 1e-2 3e-2 1e-1)")
    ap.add_argument("--noise-weight", default="1",
                    help="output-noise weight nu: a number (Appendix C: 1) or 'auto' (cross-validated "
                         "with epsilon at l0 = 1.0; needs --epsilon auto)")
    ap.add_argument("--noise-weight-grid", type=float, nargs="+", default=list(NOISE_WEIGHT_GRID),
                    help="--noise-weight auto: the values of nu cross-validated with --epsilon-grid's "
                         "(default: 1 10 100)")
    ap.add_argument("--eval-episodes", type=int, default=20, help="episodes scoring each controller")
    ap.add_argument("--data-sensor", choices=SENSORS, default=None,
                    help="identify on that sensor's bags instead of the cell's own (e.g. true: a design from "
                         "true-z data, scored and shipped for an image cell; the record's data_sensor says so)")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default="point_mass",
                    help="the plant (uniform_rod: the paper's PyBullet pole): its bags "
                         "(<sensor>_l0_<l0>_rod), checks, scores and shipped names (..._rod.json); "
                         "epsilon.json keys its choice as <sensor>_rod")
    ap.add_argument("--seed", type=int, default=0,
                    help="dataset k's trajectories are drawn with seed --seed + k (default: 0)")
    ap.add_argument("--arxhk-variant", choices=VARIANTS, default=VARIANTS[0],
                    help="ARXHK's route (cartpole_control/sysid/arxhk.py): okid, the plant's Markov "
                         "parameters, or appendix_b, the paper's appendix as written (default: %(default)s)")
    ap.add_argument("--bags-root", default=SYSID_ROOT,
                    help="the recorded bags, collect_sysid.py's output (default: bags/sysid)")
    ap.add_argument("--out", default=CONTROLLER_DIR,
                    help="where the controllers ship, with epsilon.json (default: cartpole_control/controllers)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    import torch

    from cartpole_control.sysid.cell_data import MissingData
    from cartpole_control.synthesis.shipping import SynthesisPlan, synthesize_cells

    torch.set_num_threads(1)  # the CNNs at batch 1: more threads only contend (see Perception)
    if a.samples < 100 or a.datasets < 1:
        ap.error("--samples must be >= 100 and --datasets >= 1")
    if a.noise_weight == "auto" and a.epsilon != "auto":
        ap.error("--noise-weight auto is cross-validated with epsilon: give --epsilon auto too")
    if a.epsilon == "auto" and a.data_sensor:
        ap.error("--data-sensor needs --epsilon (and --noise-weight) given as numbers")
    if a.noise_weight != "auto":
        try:
            if not float(a.noise_weight) > 0:
                raise ValueError
        except ValueError:
            ap.error(f"--noise-weight must be 'auto' or a positive number, got {a.noise_weight!r}")
    command = " ".join(["python", "scripts/synthesize.py"] + (argv if argv is not None else sys.argv[1:]))
    plan = SynthesisPlan(a.fixations, a.sensors, a.methods, a.samples, a.datasets, a.epsilon, a.noise_weight,
                         a.epsilon_grid, a.noise_weight_grid, a.eval_episodes, a.data_sensor, a.pole_model, a.seed,
                         a.arxhk_variant, a.bags_root, a.out, command)
    try:
        results = synthesize_cells(plan)
    except MissingData as e:
        ap.error(str(e))
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
