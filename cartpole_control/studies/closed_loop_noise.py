"""Closed-loop noise: the perception error a shipped controller tolerates once it is designed.

Each cell's default shipped H-infinity controller (hinf.controller_path(..., "best")) run
in-process on true z plus white Gaussian noise of each sigma [m], `episodes` episodes from the
paper's initial states (seed design.EVAL_SEED): mean reward and success rate
(closed_loop_noise.md). Cached (result_cache) under LOOP_SOURCES and this module, and the
controller file's content: a re-synthesized controller is rerun.
"""
from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.simulation import Simulation

from cartpole_control.synthesis.design import EVAL_SEED
from cartpole_control.studies.design_rows import LOOP_SOURCES
from cartpole_control.synthesis.hinf import CONTROLLER_DIR, HinfController, controller_path
from cartpole_control.studies.result_cache import ResultCache, cache_key, file_digest, source_digest
from cartpole_control.evaluation.rollout import evaluate

CLOSED_LOOP_SOURCES = LOOP_SOURCES + ("cartpole_control/studies/closed_loop_noise.py",)


class NoisyZ:
    """True z plus white Gaussian noise of sigma_m [m]: a perception of known error."""

    def __init__(self, sigma_m: float, seed: int) -> None:
        self.sigma_m, self.rng = float(sigma_m), np.random.default_rng(seed)

    def from_frame(self, frame) -> float:
        return float(frame.z_m) + self.sigma_m * float(self.rng.standard_normal())


def closed_loop_noise(cache: ResultCache, fixation_m: float, sigmas: Sequence[float], episodes: int,
                      sensor: str = "true", params: CartpoleParams = CartpoleParams(),
                      directory: str = CONTROLLER_DIR) -> list[dict]:
    """One row per sigma [m] for the cell's default controller ([] if none is shipped)."""
    path = controller_path(sensor, fixation_m, "best", directory, params.pole_model)
    if not os.path.exists(path):
        return []
    name, code, data = os.path.basename(path), source_digest(CLOSED_LOOP_SOURCES), file_digest(path)
    rows = []
    for sigma in sigmas:
        key = cache_key(f"closedloop|{name}|{sigma:g}|{episodes}", code, data)
        row = cache.get(key)
        if row is None:
            sim = Simulation(params, fixation_m=fixation_m, seed=EVAL_SEED)
            try:
                res = evaluate(sim, HinfController.from_file(path, pole_model=params.pole_model),
                               NoisyZ(sigma, EVAL_SEED), episodes)
            finally:
                sim.close()
            row = cache.put({"key": key, "fixation": fixation_m, "pole_model": params.pole_model, "sensor": sensor,
                             "controller": name, "sigma_m": sigma, "mean_reward": res["mean_reward"],
                             "success_rate": res["success_rate"]})
        rows.append(row)
    return rows


def closed_loop_table(rows: Sequence[dict], fixations: Sequence[float], sensors: Sequence[str],
                      sigmas: Sequence[float]) -> str:
    """Per (sensor, l0): the controller and its mean reward (success rate) at each sigma."""
    lines = ["| l0 | designed for | controller | " + " | ".join(f"{1000 * s:g} mm" for s in sigmas) + " |",
             "|---|---|---|" + "---|" * len(sigmas)]
    for sensor in sensors:
        for f in fixations:
            rs = [r for r in rows if r["fixation"] == f and r.get("sensor", "true") == sensor]
            if rs:
                lines.append(f"| {f:.1f} | {sensor} | {rs[0]['controller']} | " + " | ".join(
                    f"{r['mean_reward']:.0f} ({r['success_rate']:.2f})" for r in rs) + " |")
    return "\n".join(lines)


def closed_loop_document(table: str, episodes: int) -> str:
    """closed_loop_noise.md."""
    return (f"Mean reward (success rate) over {episodes} episodes of each cell's default shipped "
            "controller (designed on that perception's data with its weights) on true z plus white "
            "noise of the given standard deviation (seed 12345).\n\n" + table + "\n")
