#!/usr/bin/env python3
"""Design and ship each cell's MPC controller from its own perceived z (issue 35, item 1b).

Per observation (--sensors): the weight on z is chosen at l0 = 1.0 from --q-grid by the mean
reward of --episodes in-process episodes, then held for every l0 (--fixations), as Appendix E
holds epsilon. Per cell: ARXHK by the paper protocol's `orders` pipeline on 20,000 samples of
the cell's perceived z (bags/sysid; scripts/collect_sysid.py records them), the filter's noise
from the CNN's measured error, horizon 20, the force limit as the QP's bound. Each controller goes
to cartpole_control/controllers/mpc_<sensor>_l0_<l0>[_rod].json with its record (command, data,
order, weights and their choice, identified poles and zeros, the unconstrained law's stability
with the true linearization, the in-process score). The MPC node (cartpole_control/nodes/
mpc_node.py, run_graph.py --controller mpc) loads it. The logic is
cartpole_control/synthesis/mpc_design.py and mpc.py.

Examples:
  python scripts/design_mpc.py --sensors true
  python scripts/design_mpc.py --sensors depth rgb --fixations 1.0 0.8 --episodes 20
"""
from __future__ import annotations

import argparse
import sys

SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS
POLE_MODELS = ("point_mass", "uniform_rod")  # cartpole_sim.plant.model.POLE_MODELS
Q_GRID = (1e1, 1e2, 1e3, 1e4)  # cartpole_control.synthesis.mpc_design.Q_GRID


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(SENSORS), help="observations (default: all)")
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7], help="l0 [m]")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default="point_mass", help="the plant (default: point_mass)")
    ap.add_argument("--episodes", type=int, default=20, help="in-process episodes per score (default: 20)")
    ap.add_argument("--q-grid", type=float, nargs="+", default=list(Q_GRID),
                    help="weights on z^2 [1/m^2] tried at l0 = 1.0 (default: 10 100 1000 10000)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.episodes < 1 or any(not 0 < f <= 1 for f in a.fixations) or any(q <= 0 for q in a.q_grid):
        ap.error("--episodes must be >= 1, every l0 in (0, 1] and every q > 0")
    from tqdm import tqdm

    from cartpole_control.synthesis.mpc_design import choose_q, ship

    command = " ".join(["python", "scripts/design_mpc.py"] + (sys.argv[1:] if argv is None else list(argv)))
    bar = tqdm(total=len(a.sensors) * (len(a.q_grid) + len(a.fixations)), desc="mpc designs", unit="design")
    for s in a.sensors:
        q, choice = choose_q(s, a.pole_model, a.episodes, a.q_grid, progress=lambda: bar.update(1))
        for f in a.fixations:
            rec = ship(s, f, q, choice, command, a.pole_model, a.episodes)
            bar.update(1)
            sc = rec["score"]
            tqdm.write(f"{s} l0 = {f:.1f}: q_z {q:g}, mean reward {sc['mean_reward']:.1f}, success "
                       f"{sc['success_rate']:.2f}, LQG loop stable with the true plant: {rec['lqg_stable_with_true']} "
                       f"-> {rec['path']}")
    bar.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
