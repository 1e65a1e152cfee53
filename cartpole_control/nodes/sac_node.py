"""SAC controller node: a trained policy on the last 200 fixation estimates.

Parameters: ``policy_path`` (an SB3 .zip from scripts/train_sac.py), or ``sensor`` and
``fixation`` to pick the shipped one (cartpole_control/policies/sac_<sensor>_l0_<l0>.zip);
``recipe``: "shipped" (default) or "paper" (the policy trained by the paper's protocol,
Appendix F: sac_<sensor>_l0_<l0>_critic-z_raw_u0.zip, reading the z history alone);
``force_limit`` [N]; ``observation``: what the policy must read, "z+uK" (the z history and the
last K forces the node sent) or "z" (the z history alone, Appendix F; ablation policies); by
default (empty) the recipe's: for the shipped recipe the shipped observation of ``sensor`` (z+u10 on true z and depth, z+u50 on RGB:
sac.shipped_observation), and a policy trained on another observation is refused; ``pole_model``
(point_mass | uniform_rod: the plant the cell simulates; a rod cell's policy ends in ``_rod``,
and a policy whose metadata names the other plant is refused). The
histories are cleared at every episode start; actions are the policy's mean (deterministic
evaluation). A missing or incompatible policy exits with code 2.
"""
import sys

import torch

from cartpole_sim.cells import DEFAULT_POLE_MODEL, SAC_RECIPES, check_pole_model
from cartpole_sim.plant.model import check_fixation

from cartpole_control.nodes.controller_node import run
from cartpole_control.sac.policy import SacController, policy_path, recipe_observation


def make(node) -> SacController:
    node.declare_parameter("policy_path", "")
    node.declare_parameter("sensor", "true")
    node.declare_parameter("fixation", 1.0)
    node.declare_parameter("force_limit", 10.0)
    node.declare_parameter("observation", "")
    node.declare_parameter("pole_model", DEFAULT_POLE_MODEL)
    node.declare_parameter("recipe", "shipped")
    g = lambda name: node.get_parameter(name).value  # noqa: E731
    sensor = "true" if g("sensor") is True else str(g("sensor"))
    pole = check_pole_model(g("pole_model"))
    recipe = str(g("recipe"))
    if recipe not in SAC_RECIPES:
        raise ValueError(f"recipe must be one of {tuple(SAC_RECIPES)}, got {recipe!r}")
    observation = str(g("observation")) or recipe_observation(sensor, recipe)
    torch.set_num_threads(1)
    return SacController.load(g("policy_path") or policy_path(sensor, check_fixation(g("fixation")), pole, recipe),
                              g("force_limit"), observation=observation, pole_model=pole)


def main(args=None) -> int:
    return run("sac_controller", make, "fixation", args)


if __name__ == "__main__":
    sys.exit(main())
