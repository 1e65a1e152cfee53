"""The H-infinity controller at run time, and its saved form.

On each fixation measurement y_k = z_k [m]: u_k = C_k x_k + D_k y_k, x_{k+1} = A_k x_k + B_k y_k,
with u saturated at the actuator limit; the state x is zeroed at every episode start. A saved
controller is one JSON file holding (A_k, B_k, C_k, D_k), the model it was synthesized on, and
its checks (gamma, ||T||_inf with the true linearization, the Theorem 1 bound, the maximum
stabilized angle), so a file carries its own provenance.
"""
from __future__ import annotations

import json
import os

import numpy as np

from cartpole_sim.cells import DEFAULT_POLE_MODEL, METHODS, check_same_plant, hinf_file

CONTROLLER_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "controllers")
# What the graph uses by default: per cell, the shipped controller (of any identification
# method) with the best validation score recorded by scripts/synthesize.py (mean reward on
# the scoring episodes, seed design.EVAL_SEED, never a sweep's seeds). Every method ships and
# is one parameter away.
DEFAULT_METHOD = "best"


def controller_path(sensor: str, fixation_m: float, method: str = DEFAULT_METHOD,
                    directory: str = CONTROLLER_DIR, pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """Where the shipped controller for (sensor, l0, identification method, pole model) lives
    (cells.hinf_file: hinf_<method>_<sensor>_l0_<l0>[_rod].json).

    method "best" picks among the cell's shipped files the one of highest recorded score; with
    none shipped it names the N4SID path (which then does not exist).
    """
    if method == "best":
        return best_controller_path(sensor, fixation_m, directory, pole_model)
    if method not in METHODS:
        raise ValueError(f"method must be 'best' or one of {METHODS}, got {method!r}")
    return os.path.join(directory, hinf_file(method, sensor, fixation_m, pole_model))


def best_controller_path(sensor: str, fixation_m: float, directory: str = CONTROLLER_DIR,
                         pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """The cell's shipped controller with the best recorded score (ties: first in METHODS)."""
    best, best_score = None, -1.0
    for m in METHODS:
        path = controller_path(sensor, fixation_m, m, directory, pole_model)
        try:
            with open(path) as f:
                score = float(json.load(f).get("score", {}).get("mean_reward", 0.0))
        except (OSError, ValueError):
            continue
        if score > best_score:
            best, best_score = path, score
    return best or controller_path(sensor, fixation_m, "n4sid", directory, pole_model)


class HinfController:
    """A discrete-time linear controller u = K y with state, saturated."""

    def __init__(self, A, B, C, D, force_limit_n: float = 10.0) -> None:
        self.A = np.atleast_2d(np.asarray(A, float))
        n = self.A.shape[0]
        self.B = np.asarray(B, float).reshape(n, 1)
        self.C = np.asarray(C, float).reshape(1, n)
        self.D = float(np.asarray(D, float).reshape(-1)[0])
        self.limit = float(force_limit_n)
        self.x = np.zeros(n)

    @classmethod
    def from_file(cls, path: str, force_limit_n: float = 10.0,
                  pole_model: str | None = None) -> "HinfController":
        """Load a saved controller; with pole_model, refuse (ValueError) one whose record says it
        was synthesized for the other plant."""
        with open(path) as f:
            d = json.load(f)
        if pole_model is not None:
            check_same_plant(d, pole_model, path)
        k = d["controller"]
        return cls(k["A"], k["B"], k["C"], k["D"], force_limit_n)

    def reset(self) -> None:
        self.x[:] = 0.0

    def act(self, z_m: float) -> float:
        y = float(z_m)
        u = float(self.C[0] @ self.x) + self.D * y
        self.x = self.A @ self.x + self.B[:, 0] * y
        return float(np.clip(u, -self.limit, self.limit))


def save_controller(path: str, K, record: dict) -> None:
    """Write K (a discrete control.StateSpace) and its record as JSON."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    body = {"controller": {"A": np.asarray(K.A).tolist(), "B": np.asarray(K.B).tolist(),
                           "C": np.asarray(K.C).tolist(), "D": np.asarray(K.D).tolist(),
                           "dt_s": float(K.dt)}, **record}
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(body, f, indent=1)
    os.replace(tmp, path)
