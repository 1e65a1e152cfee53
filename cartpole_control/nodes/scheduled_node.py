"""Gain-scheduled LQ controller node (piecewise-linear LQ, synthesis/scheduled_lq.py).

Built on the cell's MPC controller file (its model identified from the cell's own perceived z,
its filter noise and weights): ``controller_path``, or ``sensor``, ``fixation`` and
``pole_model`` to pick the cell's shipped one (cartpole_control/controllers/
mpc_<sensor>_l0_<l0>[_rod].json). ``gains`` LQ gains with control weights r_u * ``ratio``^j;
``force_limit`` [N]. A file whose record names the other plant is refused with exit code 2.
"""
import os
import sys

from cartpole_sim.cells import DEFAULT_POLE_MODEL, check_pole_model
from cartpole_sim.plant.model import check_fixation

from cartpole_control.nodes.controller_node import run
from cartpole_control.synthesis.mpc import mpc_path
from cartpole_control.synthesis.scheduled_lq import Schedule, ScheduledLqController


def make(node) -> ScheduledLqController:
    node.declare_parameter("controller_path", "")
    node.declare_parameter("sensor", "true")
    node.declare_parameter("fixation", 1.0)
    node.declare_parameter("force_limit", 10.0)
    node.declare_parameter("gains", Schedule.gains)
    node.declare_parameter("ratio", Schedule.ratio)
    node.declare_parameter("pole_model", DEFAULT_POLE_MODEL)
    g = lambda name: node.get_parameter(name).value  # noqa: E731
    sensor = "true" if g("sensor") is True else str(g("sensor"))
    pole = check_pole_model(g("pole_model"))
    path = g("controller_path") or mpc_path(sensor, check_fixation(g("fixation")), pole)
    if not os.path.exists(path):
        raise FileNotFoundError(
            f"no MPC controller (the scheduled controller's model) at {path}. Make it with: python "
            f"scripts/design_mpc.py --sensors {sensor} --fixations {g('fixation'):g}"
            + (f" --pole-model {pole}" if pole != DEFAULT_POLE_MODEL else ""))
    schedule = Schedule(gains=int(g("gains")), ratio=float(g("ratio")))
    return ScheduledLqController.from_mpc_file(path, schedule, g("force_limit"), pole_model=pole)


def main(args=None) -> int:
    return run("scheduled_controller", make, "fixation", args)


if __name__ == "__main__":
    sys.exit(main())
