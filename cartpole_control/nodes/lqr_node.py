"""Oracle controller node: LQR on the ground-truth joint states (not a perception controller)."""
import sys

from cartpole_sim.plant.model import POLE_MODELS, CartpoleParams

from cartpole_control.nodes.controller_node import run
from cartpole_control.synthesis.lqr import LqrController


def make(node) -> LqrController:
    node.declare_parameter("pole_model", "point_mass")
    node.declare_parameter("force_limit", 10.0)
    pole = node.get_parameter("pole_model").value
    if pole not in POLE_MODELS:
        raise ValueError(f"parameter pole_model must be one of {POLE_MODELS}, got {pole!r}")
    return LqrController(CartpoleParams(pole_model=pole, force_limit_n=node.get_parameter("force_limit").value))


def main(args=None) -> int:
    return run("lqr_controller", make, "joint_states", args)


if __name__ == "__main__":
    sys.exit(main())
