#!/usr/bin/env python3
"""Tab. 2 and Fig. 4 of the paper from our recorded bags, with the paper's values beside ours.

Tab. 2: the maximum stabilized initial angle of an H-infinity controller synthesized on a
full-state least-squares model fit to 100 trajectories, tested with the three observations
(true z, depth CNN, RGB CNN), and of one synthesized on an N4SID model of true z.
Fig. 4: ARXHK sample complexity - the maximum stabilized angle against the identification
budget (100 to 20,000 samples), median and quartiles over --datasets random datasets, per
fixation, one panel per observation; N4SID beside it (dashed) unless --fig4-methods arxhk.

Identification check: per fixation, the poles and zeros of each method's model (20,000
samples of true-z data, dataset 0) beside the analytic ones of the ZOH linearization, and of
ARXHK and N4SID on h + l0 theta computed from the recorded states (the output without its
sin nonlinearity) (ident.md).

Noise study (beyond the paper): the same true-z bags with white noise of --noise-sigmas [m]
added to z, ARXHK and N4SID at 20,000 samples on --noise-datasets datasets: how many of the
resulting controllers are internally stable with the true plant. It measures how much
perception error identification tolerates (our CNNs err by 12-53 mm RMS, the paper's 0.5-4 mm).

Closed-loop noise: the cell's default shipped true-z controller run in-process on true z plus
white noise of --noise-sigmas, --noise-episodes episodes (seed 12345): the perception error a
controller tolerates once it is designed (closed_loop_noise.md).

Shipped controllers: one row per file in cartpole_control/controllers/ (shipped.md): its
epsilon, gamma, ||T||_inf with the true plant against the bound, validation reward and
maximum stabilized angle, and which one the graph uses by default ("best").

Every design is checked (internal stability with the model and the true ZOH plant) and
carries gamma, ||T||_inf with the true plant and the Theorem 1 bound. Results are cached in
--cache (runs/control/cache.jsonl, not committed) as they are computed, so an interrupted report
resumes; an entry is keyed on the code that computed it and on its input (the bags' data, the
CNN's weights, the controller file), so changed code or data is recomputed
(cartpole_control/studies/result_cache.py). Without the bags a report needs, it writes nothing and exits
2 naming the scripts/collect_sysid.py command that records them. epsilon per sensor is
read from cartpole_control/controllers/epsilon.json (scripts/synthesize.py --epsilon auto),
else the paper's values. With --json the last stdout line is a JSON list of objects with
fixation, sensor, method, samples, gamma, hinf_T, bound, max_angle_deg.

--pole-model uniform_rod reports on the rod plant (bags <sensor>_l0_<l0>_rod, controllers
hinf_<method>_<sensor>_l0_<l0>_rod.json, weights epsilon.json's <sensor>_rod) into
reports/control_rod. --weights cartpole_control/controllers/paper_weights.json designs with the
paper's weights instead (Appendix E's epsilon, nu = 1): with the rod and Tab. 2's unclamped
protocol, that is Tab. 2 as the paper ran it (README, The paper as it was run).

The sections are modules of cartpole_control (control_report.py runs them: tab2,
sample_complexity, ident_check, noise_study, closed_loop_noise, shipped_table).

Example:
  python scripts/control_report.py --fixations 1.0 0.9 0.8 0.7 --sensors true depth rgb --json
  python scripts/control_report.py --sensors true --pole-model uniform_rod --skip-fig4 --noise-sigmas
  python scripts/control_report.py --sensors true depth rgb --pole-model uniform_rod --skip-fig4 \
      --noise-sigmas --weights cartpole_control/controllers/paper_weights.json --out reports/control_rod_paper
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
DEFAULT_OUT = os.path.join(ROOT, "reports", "control")  # cartpole_control.studies.control_report.default_out()
IO_METHODS = ("arxhk", "n4sid")  # cartpole_control.studies.ident_check.IO_METHODS
NOISE_SIGMAS_M = (0.0, 0.0005, 0.001, 0.002, 0.005, 0.013)  # cartpole_control.studies.noise_study.NOISE_SIGMAS_M
CACHE_DIR = os.path.join(ROOT, "runs", "control")  # cartpole_control.studies.result_cache.CACHE_DIR
BUDGETS = (100, 1000, 5000, 10000, 15000, 20000)  # cartpole_control.studies.sample_complexity.BUDGETS
# cartpole_control.synthesis.weight_selection.WEIGHTS_FILE
WEIGHTS_FILE = os.path.join(ROOT, "cartpole_control", "controllers", "epsilon.json")
SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS
POLE_MODELS = ("point_mass", "uniform_rod")  # cartpole_sim.plant.model.POLE_MODELS

PAPER_WEIGHTS_FILE = os.path.join(os.path.dirname(WEIGHTS_FILE), "paper_weights.json")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7],
                    help="l0 [m] of every section (default: 1.0 0.9 0.8 0.7)")
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=["true"],
                    help="the observations Tab. 2's full-state controllers and the closed-loop noise runs are "
                         "tested with, and Fig. 4's data unless --fig4-sensors (default: true)")
    ap.add_argument("--budgets", type=int, nargs="+", default=list(BUDGETS),
                    help="Fig. 4's identification budgets in samples (default: Appendix E's 100 1000 5000 10000 "
                         "15000 20000)")
    ap.add_argument("--datasets", type=int, default=7, help="random datasets per budget (paper: 7)")
    ap.add_argument("--iterations", type=int, default=10, help="bisection steps (15 deg / 2^k)")
    ap.add_argument("--bags-root", default=SYSID_ROOT,
                    help="the recorded bags, collect_sysid.py's output (default: bags/sysid)")
    ap.add_argument("--out", default=None, help=f"default: {os.path.relpath(DEFAULT_OUT)} "
                                                "(reports/control_rod for the uniform rod)")
    ap.add_argument("--cache", default=os.path.join(CACHE_DIR, "cache.jsonl"),
                    help="resumable results, keyed on code and input (default under runs/, gitignored)")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default="point_mass",
                    help="the plant: its bags, controllers and weights (uniform_rod: the _rod ones)")
    ap.add_argument("--weights", default=WEIGHTS_FILE,
                    help="(epsilon, nu) per perception and plant, as epsilon.json (default: the chosen ones, "
                         f"{os.path.relpath(WEIGHTS_FILE)}); the paper's: "
                         f"{os.path.relpath(PAPER_WEIGHTS_FILE)}")
    ap.add_argument("--skip-fig4", action="store_true",
                    help="leave Fig. 4 (the sample-complexity designs) out, and the bags only it reads")
    ap.add_argument("--fig4-sensors", nargs="+", choices=SENSORS, default=None,
                    help="the data Fig. 4 identifies on (default: --sensors); each image panel costs "
                         "about 670 designs")
    ap.add_argument("--fig4-methods", nargs="+", choices=IO_METHODS, default=list(IO_METHODS),
                    help="identification methods on the sample-complexity plot (paper: ARXHK)")
    ap.add_argument("--noise-sigmas", type=float, nargs="*", default=list(NOISE_SIGMAS_M),
                    help="noise study: white-noise std on z [m] (none: skip the study)")
    ap.add_argument("--noise-datasets", type=int, default=5,
                    help="noise study: random 20,000-sample datasets per sigma and method (default: 5)")
    ap.add_argument("--noise-episodes", type=int, default=20, help="closed-loop noise: episodes per sigma")
    ap.add_argument("--json", action="store_true",
                    help="print the designs as a JSON list as the last stdout line (fixation, sensor, method, "
                         "samples, gamma, hinf_T, bound, max_angle_deg, ...)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if not os.path.isfile(a.weights):
        ap.error(f"--weights: no such file: {a.weights}")
    import torch

    from cartpole_control.sysid.cell_data import MissingData
    from cartpole_control.studies.control_report import ReportPlan, run_report

    torch.set_num_threads(1)  # the CNNs at batch 1: more threads only contend (see Perception)
    plan = ReportPlan(a.fixations, a.sensors, a.budgets, a.datasets, a.iterations, a.bags_root, a.out, a.cache,
                      a.skip_fig4, a.fig4_sensors, a.fig4_methods, a.noise_sigmas, a.noise_datasets,
                      a.noise_episodes, a.pole_model, weights=a.weights)
    try:
        out = run_report(plan)
    except MissingData as e:
        print(f"control_report: {e}; nothing was written", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
