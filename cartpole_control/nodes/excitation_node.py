"""Excitation controller node for system identification: answers each fixation with
u ~ U[-amplitude, amplitude] (parameters ``seed``, ``amplitude`` [N], default 10)."""
import sys

from cartpole_control.nodes.controller_node import run
from cartpole_control.sysid.excitation import ExcitationController


def make(node) -> ExcitationController:
    node.declare_parameter("seed", 0)
    node.declare_parameter("amplitude", 10.0)
    return ExcitationController(node.get_parameter("seed").value, node.get_parameter("amplitude").value)


def main(args=None) -> int:
    return run("excitation_controller", make, "fixation", args)


if __name__ == "__main__":
    sys.exit(main())
