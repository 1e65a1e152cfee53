"""The shipped controller of a cell, as the graph's controller node would load it, for the
studies and experiments that run it in-process."""
from __future__ import annotations

from cartpole_control.sac.policy import SacController, policy_path
from cartpole_control.synthesis.hinf import HinfController, controller_path


def shipped_controller(controller: str, sensor: str, fixation_m: float, pole_model: str = "point_mass"):
    """The controller the graph's node would load for the cell: 'hinf' (hinf.py's default
    method) or 'sac' (the shipped policy), of the cell's pole model."""
    if controller == "hinf":
        return HinfController.from_file(controller_path(sensor, fixation_m, pole_model=pole_model),
                                        pole_model=pole_model)
    if controller == "sac":
        return SacController.load(policy_path(sensor, fixation_m, pole_model), pole_model=pole_model)
    raise ValueError(f"controller must be 'hinf' or 'sac', got {controller!r}")
