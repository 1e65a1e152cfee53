#!/usr/bin/env python3
"""The paper's conjecture (issue 35): region of attraction and samples per controller family.

For every cell (--cells, default every sensor at l0 1.0 0.9 0.8 0.7) and family (--controllers:
the shipped H-infinity controller, the MPC controller, the gain-scheduled LQ controller on the
MPC's model, the SAC policy, as the graph's nodes load them; and an ablation, the image cell's MPC on the model identified from true z), in-process with the cell's renderer and CNN: the region of attraction from rest on a grid
of (h0, theta0), the mean reward of --episodes episodes from the paper's random initial states,
and the environment samples the controller was made from. Writes OUT/conjecture.json,
conjecture.md and conjecture.png. Rows are kept in --store as they are done, keyed by the code,
the controller file and the CNN, so an interrupted run resumes and a rerun measures only what
changed. The study is cartpole_control/studies/conjecture.py.

Examples:
  python scripts/conjecture.py                                   # 12 cells x 3 families
  python scripts/conjecture.py --cells rgb:1.0 rgb:0.8 --controllers mpc sac --episodes 10
  python scripts/conjecture.py --cells rgb:0.8 --budget-cells rgb:0.8 --sac-snapshots runs/sac_snapshots/rgb_0.8/sac_rgb_l0_0.80_snapshots
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys

from cartpole_sim import cells as cell_names  # light: no torch before --help

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAMILIES = ("hinf", "mpc", "scheduled", "sac")  # cartpole_control/studies/shipped_controllers.FAMILIES
ABLATIONS = ("mpc_true_model",)  # cartpole_control/studies/conjecture.ABLATIONS


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=cell_names.sensor_l0_arg, nargs="+", default=None, metavar="SENSOR:L0",
                    help="cells (default: every sensor at l0 1.0 0.9 0.8 0.7)")
    ap.add_argument("--controllers", nargs="+", choices=FAMILIES + ABLATIONS, default=list(FAMILIES + ABLATIONS),
                    help="controller families, and mpc_true_model: the cell's MPC on the true-z cell's model, "
                         "an ablation on the image cells (default: all)")
    ap.add_argument("--pole-model", choices=cell_names.POLE_MODELS, default="point_mass", help="the plant")
    ap.add_argument("--episodes", type=int, default=20, help="episodes from random initial states per row")
    ap.add_argument("--positions", type=float, nargs="+", default=None, metavar="H0",
                    help="h0 [m] of the grid (default -0.4 -0.2 0 0.2 0.4)")
    ap.add_argument("--angles", type=float, nargs="+", default=None, metavar="THETA0",
                    help="theta0 [deg] of the grid (default -14 to 14 in steps of 2)")
    ap.add_argument("--budget-cells", type=cell_names.sensor_l0_arg, nargs="*", default=[], metavar="SENSOR:L0",
                    help="cells whose model-based families are identified again from fewer samples (the samples "
                         "axis; needs the cell's bags, scripts/collect_sysid.py; default: none)")
    ap.add_argument("--budgets", type=int, nargs="+", default=[2_000, 5_000, 10_000, 15_000, 20_000],
                    metavar="SAMPLES", help="identification samples of the samples axis (default 2000 5000 10000 "
                                            "15000 20000)")
    ap.add_argument("--sac-snapshots", nargs="*", default=[], metavar="DIR",
                    help="SAC's side of the samples axis: <policy>_snapshots/ directories of training runs "
                         "(scripts/train_sac.py --snapshot-every N), each snapshot measured on its run's cell "
                         "(default: none)")
    ap.add_argument("--store", default=os.path.join(ROOT, "runs", "conjecture", "rows.jsonl"),
                    help="where rows are kept as they are done (default runs/conjecture/rows.jsonl)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "conjecture"), help="where the report goes")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.episodes < 2:
        ap.error("--episodes must be >= 2")
    if min(a.budgets) < 200:
        ap.error("--budgets must be >= 200 samples")
    if a.angles is not None and any(abs(x) >= 15 for x in a.angles):
        ap.error("--angles must be inside the failure limit, |theta0| < 15 deg")
    if a.positions is not None and any(abs(x) >= 0.6 for x in a.positions):
        ap.error("--positions must be inside the failure limit, |h0| < 0.6 m")
    from tqdm import tqdm

    from cartpole_control.evaluation.region_of_attraction import ANGLES_DEG, POSITIONS_M
    from cartpole_control.studies import conjecture, conjecture_budgets, conjecture_report, sac_snapshots
    from cartpole_control.sysid.cell_data import MissingData

    cells = a.cells or [(s, f) for f in cell_names.FIXATIONS for s in cell_names.SENSORS]
    positions = tuple(a.positions) if a.positions else POSITIONS_M
    angles = tuple(a.angles) if a.angles else ANGLES_DEG
    command = "python scripts/conjecture.py" + "".join(f" {shlex.quote(x)}" for x in (argv if argv is not None else sys.argv[1:]))
    todo = conjecture.applicable(cells, a.controllers, a.pole_model)
    try:
        snapshots = [sac_snapshots.read_snapshots(d) for d in a.sac_snapshots]
    except ValueError as e:
        ap.error(f"--sac-snapshots: {e}")
    extra = len(a.budget_cells) * len(a.budgets) * len(conjecture_budgets.FAMILIES)
    extra += sum(len(index["snapshots"]) for index in snapshots)
    with tqdm(total=(len(todo) + extra) * len(positions) * len(angles), desc="conjecture",
              unit="trial") as bar:
        rows = conjecture.rows(cells, a.controllers, a.pole_model, a.episodes, a.store, positions, angles,
                               progress=lambda: bar.update(1))
        budget_rows = []
        try:
            for sensor, l0 in a.budget_cells:
                budget_rows += conjecture_budgets.budget_rows(sensor, l0, a.budgets, pole_model=a.pole_model,
                                                              episodes=a.episodes, store=a.store,
                                                              positions_m=positions, angles_deg=angles,
                                                              progress=lambda: bar.update(1))
        except MissingData as e:
            print(f"conjecture: {e}; nothing was written", file=sys.stderr)
            return 2
        for directory in a.sac_snapshots:
            budget_rows += sac_snapshots.sac_snapshot_rows(directory, a.episodes, a.store, positions, angles,
                                                                progress=lambda: bar.update(1))
    conjecture_report.write(rows, a.out, command, budget_rows)
    print(conjecture_report.conclusion(rows, budget_rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
