"""Measuring a shipped perception map: its error on fresh poses, along a closed-loop run, and
its inference time. Used by scripts/perception_report.py; no ROS.
"""
from __future__ import annotations

import time

import numpy as np
import torch

from cartpole_sim.plant.camera import Camera, CameraConfig
from cartpole_sim.plant.fixation import fixation_depth
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.physics import CartpoleWorld
from cartpole_sim.plant.simulation import Simulation

from cartpole_perception.dataset import THETA_RANGE_RAD, X_RANGE_M
from cartpole_perception.estimator import FixationEstimator

EVAL_SEED = 987654  # not a training seed


def fresh_poses(est: FixationEstimator, n: int, seed: int = EVAL_SEED) -> dict:
    """z_hat on n poses uniform over the training range, rendered with a seed no training used.

    Returns arrays h [m], theta [rad], z [m], z_hat [m], and the per-image inference time [s]
    (batch 1, the estimator's path, torch's current thread count).
    """
    l0 = est.fixation_m
    world, camera = CartpoleWorld(fixation_m=l0), Camera(CameraConfig())
    rng = np.random.default_rng([seed, int(round(l0 * 100))])
    h, th = rng.uniform(-X_RANGE_M, X_RANGE_M, n), rng.uniform(-THETA_RANGE_RAD, THETA_RANGE_RAD, n)
    z_hat, times = np.empty(n), np.empty(n)
    for i in range(n):
        world.reset([h[i], 0.0, th[i], 0.0])
        rgb, depth = camera.render(world.client)
        image = depth if est.sensor == "depth" else rgb
        if i == 0:
            for _ in range(5):
                est.from_image(image)  # warm-up
        t0 = time.perf_counter()
        z_hat[i] = est.from_image(image)
        times[i] = time.perf_counter() - t0
    world.close()
    z = np.array([fixation_depth(a, b, l0) for a, b in zip(h, th)])
    return {"h": h, "theta": th, "z": z, "z_hat": z_hat, "infer_s": times}


def closed_loop_errors(est: FixationEstimator, controller, episodes: int, seed: int = EVAL_SEED,
                       params: CartpoleParams = CartpoleParams()) -> list[dict]:
    """The perception error along closed-loop episodes: `controller` acts on the true z (so the
    trajectory is the one a perfect sensor gives) on the plant of `params`, every frame is
    rendered and the CNN's z_hat recorded beside it. One dict per episode with arrays
    state (T, 4), z, z_hat."""
    sim = Simulation(params, fixation_m=est.fixation_m, seed=seed, render=(est.sensor,))
    out = []
    for _ in range(episodes):
        sim.start_episode()
        controller.reset()
        states, z, z_hat = [], [], []
        while True:
            frame = sim.observe()
            states.append(frame.state)
            z.append(frame.z_m)
            z_hat.append(est.from_frame(frame))
            if sim.step(controller.act(frame.z_m)) is not None:
                break
        out.append({"state": np.array(states), "z": np.array(z), "z_hat": np.array(z_hat)})
    sim.close()
    return out


def infer_ms(est: FixationEstimator, image, threads: int, repeats: int = 300) -> float:
    """Median time [ms] of one batch-1 inference on `threads` torch threads, after warm-up."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    for _ in range(20):
        est.from_image(image)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        est.from_image(image)
        times.append(time.perf_counter() - t0)
    torch.set_num_threads(before)
    return 1e3 * float(np.median(times))
