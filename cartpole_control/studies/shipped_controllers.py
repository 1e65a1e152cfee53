"""The shipped controller of a cell, as the graph's controller node would load it, for the
studies and experiments that run it in-process."""
from __future__ import annotations

from cartpole_control.sac.policy import SacController, policy_path
from cartpole_control.synthesis.hinf import HinfController, controller_path
from cartpole_control.synthesis.mpc import MpcController, mpc_path
from cartpole_control.synthesis.scheduled_lq import ScheduledLqController

FAMILIES = ("hinf", "mpc", "scheduled", "sac")


def shipped_file(controller: str, sensor: str, fixation_m: float, pole_model: str = "point_mass") -> str:
    """The file the graph's node would load for the cell: the H-infinity controller of hinf.py's
    default method, the MPC controller (also the gain-scheduled LQ controller's model and
    weights), or the SAC policy (.zip)."""
    if controller == "hinf":
        return controller_path(sensor, fixation_m, pole_model=pole_model)
    if controller in ("mpc", "scheduled"):
        return mpc_path(sensor, fixation_m, pole_model)
    if controller == "sac":
        return policy_path(sensor, fixation_m, pole_model)
    raise ValueError(f"controller must be one of {FAMILIES}, got {controller!r}")


def shipped_controller(controller: str, sensor: str, fixation_m: float, pole_model: str = "point_mass"):
    """The controller the graph's node would load for the cell (shipped_file), of the cell's
    pole model."""
    path = shipped_file(controller, sensor, fixation_m, pole_model)
    if controller == "hinf":
        return HinfController.from_file(path, pole_model=pole_model)
    if controller == "mpc":
        return MpcController.from_file(path, pole_model=pole_model)
    if controller == "scheduled":
        return ScheduledLqController.from_mpc_file(path, pole_model=pole_model)
    return SacController.load(path, pole_model=pole_model)
