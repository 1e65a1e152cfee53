"""H-infinity controller node: loads a saved controller and answers each fixation with a force.

Parameters: ``controller_path`` (a JSON file from scripts/synthesize.py), or ``sensor``,
``fixation`` and ``method`` (best | fullstate | arxhk | n4sid) to pick the shipped one
(cartpole_control/controllers/hinf_<method>_<sensor>_l0_<l0>.json; "best": the cell's
best-scoring one, see hinf.DEFAULT_METHOD); ``pole_model`` (point_mass | uniform_rod: the
plant the cell simulates; a rod cell's files end in ``_rod``, and a controller whose record
names the other plant is refused with exit code 2); ``force_limit`` [N].
"""
import os
import sys

from cartpole_sim.cells import DEFAULT_POLE_MODEL, check_pole_model
from cartpole_sim.plant.model import check_fixation

from cartpole_control.nodes.controller_node import run
from cartpole_control.synthesis.hinf import DEFAULT_METHOD, HinfController, controller_path


def make(node) -> HinfController:
    node.declare_parameter("controller_path", "")
    node.declare_parameter("sensor", "true")
    node.declare_parameter("fixation", 1.0)
    node.declare_parameter("method", DEFAULT_METHOD)
    node.declare_parameter("force_limit", 10.0)
    node.declare_parameter("pole_model", DEFAULT_POLE_MODEL)
    g = lambda name: node.get_parameter(name).value  # noqa: E731
    sensor = "true" if g("sensor") is True else str(g("sensor"))
    pole = check_pole_model(g("pole_model"))
    path = g("controller_path") or controller_path(sensor, check_fixation(g("fixation")), g("method"),
                                                   pole_model=pole)
    if not os.path.exists(path):
        raise FileNotFoundError(
            f"no H-infinity controller at {path}. Make it with: python scripts/synthesize.py "
            f"--fixations {g('fixation'):g} --sensors {sensor} --methods "
            f"{'n4sid' if g('method') == 'best' else g('method')}"
            + (f" --pole-model {pole}" if pole != DEFAULT_POLE_MODEL else ""))
    return HinfController.from_file(path, g("force_limit"), pole_model=pole)


def main(args=None) -> int:
    return run("hinf_controller", make, "fixation", args)


if __name__ == "__main__":
    sys.exit(main())
