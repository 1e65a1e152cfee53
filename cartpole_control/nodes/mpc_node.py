"""MPC controller node: loads a saved MPC controller and answers each fixation with a force.

Parameters: ``controller_path`` (a JSON file from cartpole_control/synthesis/mpc.save_mpc), or
``sensor``, ``fixation`` and ``pole_model`` to pick the cell's shipped one
(cartpole_control/controllers/mpc_<sensor>_l0_<l0>[_rod].json); ``force_limit`` [N], the QP's
bound; ``time_limit`` [s], OSQP's budget per period, beyond which the step falls back to the LQ
law (counted in the controller's ``fallbacks``). A controller whose record names the other
plant is refused with exit code 2.
"""
import os
import sys

from cartpole_sim.cells import DEFAULT_POLE_MODEL, check_pole_model
from cartpole_sim.plant.model import check_fixation

from cartpole_control.nodes.controller_node import run
from cartpole_control.synthesis.mpc import MpcController, mpc_path


def cell_mpc_file(node) -> tuple[str, str]:
    """(path, pole model) of the MPC controller file the node's parameters name: it declares
    ``controller_path``, ``sensor``, ``fixation``, ``pole_model`` and ``force_limit``; a missing
    file raises FileNotFoundError naming the command that makes it."""
    node.declare_parameter("controller_path", "")
    node.declare_parameter("sensor", "true")
    node.declare_parameter("fixation", 1.0)
    node.declare_parameter("force_limit", 10.0)
    node.declare_parameter("pole_model", DEFAULT_POLE_MODEL)
    g = lambda name: node.get_parameter(name).value  # noqa: E731
    sensor = "true" if g("sensor") is True else str(g("sensor"))
    pole = check_pole_model(g("pole_model"))
    path = g("controller_path") or mpc_path(sensor, check_fixation(g("fixation")), pole)
    if not os.path.exists(path):
        raise FileNotFoundError(
            f"no MPC controller at {path}. Make it with: python scripts/design_mpc.py --sensors {sensor} "
            f"--fixations {g('fixation'):g}" + (f" --pole-model {pole}" if pole != DEFAULT_POLE_MODEL else ""))
    return path, pole


def make(node) -> MpcController:
    path, pole = cell_mpc_file(node)
    node.declare_parameter("time_limit", 0.010)
    g = lambda name: node.get_parameter(name).value  # noqa: E731
    if not g("time_limit") > 0:
        raise ValueError(f"parameter time_limit must be > 0 [s], got {g('time_limit')}")
    return MpcController.from_file(path, g("force_limit"), pole_model=pole, time_limit_s=g("time_limit"))


def main(args=None) -> int:
    return run("mpc_controller", make, "fixation", args)


if __name__ == "__main__":
    sys.exit(main())
