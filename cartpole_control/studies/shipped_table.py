"""The shipped H-infinity controllers' records as a table (shipped.md).

One row per file in cartpole_control/controllers/ of the plant (cells.hinf_file:
hinf_<method>_<sensor>_l0_<l0>[_rod].json, written by scripts/synthesize.py): epsilon, nu,
gamma, ||T||_inf with the true plant against the Theorem 1 bound, validation reward, maximum
stabilized angle [deg], and whether the graph runs it by default (the best validation score).
"""
from __future__ import annotations

import json
import os
from collections.abc import Sequence

from cartpole_sim.cells import DEFAULT_POLE_MODEL, METHODS, SENSORS

from cartpole_control.synthesis.hinf import CONTROLLER_DIR, controller_path

SHIPPED_HEADER = ("| sensor | l0 | method | epsilon | nu | gamma | ||T||inf (true plant) | bound | reward (validation) "
                  "| max angle [deg] | default |", "|---|---|---|---|---|---|---|---|---|---|---|")


def shipped_row(record: dict, sensor: str, fixation_m: float, method: str, default: bool) -> str:
    """One controller's markdown row from its saved record."""
    t = "unstable" if not record["stable_with_true"] else f"{record['hinf_T']:.2f}"
    return (f"| {sensor} | {fixation_m:.1f} | {method} | {record['epsilon']:g} | {record.get('noise_weight', 1.0):g} | "
            f"{record['gamma']:.0f} | {t} | {record['bound']:.2f} | {record['score']['mean_reward']:.0f} | "
            f"{record['max_angle_deg']:.2f} | {'yes' if default else ''} |")


def shipped_rows(fixations: Sequence[float], pole_model: str = DEFAULT_POLE_MODEL,
                 directory: str = CONTROLLER_DIR, sensors: Sequence[str] = SENSORS) -> list[str]:
    """The rows of every shipped file, per sensor, fixation and method (absent files skipped)."""
    rows = []
    for sensor in sensors:
        for f in fixations:
            best = controller_path(sensor, f, "best", directory, pole_model)
            for m in METHODS:
                path = controller_path(sensor, f, m, directory, pole_model)
                if os.path.exists(path):
                    with open(path) as fh:
                        rows.append(shipped_row(json.load(fh), sensor, f, m, path == best))
    return rows


def shipped_document(rows: Sequence[str]) -> str:
    """shipped.md."""
    return ("The shipped H-infinity controllers (scripts/synthesize.py); reward: mean over the "
            "validation episodes (seed 12345) with the cell's perception.\n\n"
            + "\n".join([*SHIPPED_HEADER, *rows]) + "\n")
