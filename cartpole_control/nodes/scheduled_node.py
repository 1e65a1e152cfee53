"""Gain-scheduled LQ controller node (piecewise-linear LQ, synthesis/scheduled_lq.py).

Built on the cell's MPC controller file (its model identified from the cell's own perceived z,
its filter noise and weights): ``controller_path``, or ``sensor``, ``fixation`` and
``pole_model`` to pick the cell's shipped one (cartpole_control/controllers/
mpc_<sensor>_l0_<l0>[_rod].json). ``gains`` LQ gains with control weights r_u * ``ratio``^j;
``force_limit`` [N]. A file whose record names the other plant is refused with exit code 2.
"""
import sys

from cartpole_control.nodes.controller_node import run
from cartpole_control.nodes.mpc_node import cell_mpc_file
from cartpole_control.synthesis.scheduled_lq import Schedule, ScheduledLqController


def make(node) -> ScheduledLqController:
    path, pole = cell_mpc_file(node)
    node.declare_parameter("gains", Schedule.gains)
    node.declare_parameter("ratio", Schedule.ratio)
    g = lambda name: node.get_parameter(name).value  # noqa: E731
    schedule = Schedule(gains=int(g("gains")), ratio=float(g("ratio")))
    return ScheduledLqController.from_mpc_file(path, schedule, g("force_limit"), pole_model=pole)


def main(args=None) -> int:
    return run("scheduled_controller", make, "fixation", args)


if __name__ == "__main__":
    sys.exit(main())
