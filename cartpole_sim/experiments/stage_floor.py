"""The per-stage compute floor of one loop step: median ms per call of each stage, in-process.

A step of the loop is a physics step, a render (image sensors), a CNN inference (depth or RGB)
and a controller's answer (H-infinity or SAC). ``stage_floor`` times each alone on this
machine (torch's current thread count; the nodes use one); ``floor_by_sensor`` sums the stages
a sensor and a controller run: the fastest a step can be, whatever carries the messages.
Used by the loop benchmark (cartpole_sim/experiments/bench.py); no ROS.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from cartpole_sim.cells import CONTROLLERS, SENSORS
from cartpole_sim.plant.simulation import Simulation


def median_ms(fn: Callable[[], object], n: int, warmup: int = 20) -> float:
    """Median wall time [ms] of n calls of fn, after `warmup` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def stage_floor(fixation_m: float, sac_path: str, n: int) -> dict[str, float]:
    """Median ms per call, n calls each, of physics_step, render, cnn_depth, cnn_rgb (the
    shipped CNNs at l0 = fixation_m [m]), controller_hinf (the shipped true-z controller) and
    controller_sac (the policy at sac_path)."""
    from cartpole_control.studies.shipped_controllers import shipped_controller
    from cartpole_control.sac.policy import SacController
    from cartpole_perception.estimator import FixationEstimator

    sim = Simulation(fixation_m=fixation_m, seed=0)
    sim.start_episode()

    def physics() -> None:
        if sim.step(0.0) is not None:
            sim.start_episode()

    out = {"physics_step": median_ms(physics, n)}
    sim.start_episode()
    rgb, depth = sim.camera.render(sim.world.client)
    out["render"] = median_ms(lambda: sim.camera.render(sim.world.client), n)
    sim.close()
    for modality, image in (("depth", depth), ("rgb", rgb)):
        est = FixationEstimator(modality, fixation_m)
        out[f"cnn_{modality}"] = median_ms(lambda: est.from_image(image), n)
    hinf = shipped_controller("hinf", "true", fixation_m)
    out["controller_hinf"] = median_ms(lambda: hinf.act(0.01), n)
    sac = SacController.load(sac_path)
    out["controller_sac"] = median_ms(lambda: sac.act(0.01), n)
    return out


def floor_by_sensor(stages: dict[str, float]) -> dict[str, dict]:
    """Per "<sensor>/<controller>": floor_ms (the summed stages [ms]), floor_steps_per_s, and
    the slowest stage with its share of the floor. A true-z step renders nothing and runs no CNN."""
    out = {}
    for sensor in SENSORS:
        for name in CONTROLLERS:
            parts = {"physics_step": stages["physics_step"], f"controller_{name}": stages[f"controller_{name}"]}
            if sensor != "true":
                parts["render"] = stages["render"]
                parts[f"cnn_{sensor}"] = stages[f"cnn_{sensor}"]
            total = sum(parts.values())
            top = max(parts, key=parts.get)
            out[f"{sensor}/{name}"] = {"floor_ms": total, "floor_steps_per_s": 1e3 / total,
                                      "slowest": top, "slowest_share": parts[top] / total}
    return out
