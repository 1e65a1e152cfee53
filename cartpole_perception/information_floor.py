"""How much the rendered image itself tells about z: the error no estimator can avoid.

The camera renders 100 x 120 pixels without anti-aliasing, so neighbouring poses can give the
very same RGB image. Along a line of cart positions h at a fixed pole angle theta, z = h + l0
sin(theta) + const, so a run of identical images spans an interval of z as long as its span of
h. Any estimator returns one z for one image; the best one returns the run's midpoint, and for
poses uniform in h its error is uniform over +-L/2 on a run of z-span L. The RMSE over the runs
of many lines is then sqrt(sum n_i L_i^2 / 12 / sum n_i) (n_i samples in run i): a floor that
depends on the renderer alone. It is an estimate from lines: a set of identical images spans at
least as much z in (h, theta) as on any line through it, so the true floor is at least this,
up to the sampling: a run is counted as one step long at least, which adds up to step/sqrt(12)
(0.14 mm at the report's 0.5 mm step).

Plain functions on the sim's renderer; no ROS, no torch. Used by the RGB study
(cartpole_sim/experiments/rgb_study.py).
"""
from __future__ import annotations

import hashlib

import numpy as np

from cartpole_sim.plant.camera import Camera, CameraConfig
from cartpole_sim.plant.fixation import fixation_depth
from cartpole_sim.plant.physics import CartpoleWorld

from cartpole_perception.dataset import THETA_RANGE_RAD, X_RANGE_M


def identical_runs(keys: list) -> list[tuple[int, int]]:
    """[(first, last)] index ranges of consecutive equal keys, covering every index once."""
    runs, start = [], 0
    for i in range(1, len(keys) + 1):
        if i == len(keys) or keys[i] != keys[start]:
            runs.append((start, i - 1))
            start = i
    return runs


def floor_from_runs(spans_m: np.ndarray, counts: np.ndarray) -> dict:
    """The floor of runs of z-span spans_m [m] holding counts samples each: the RMSE of the best
    estimator (a run's midpoint, error uniform over +-span/2) and the worst case, in mm."""
    spans_m, counts = np.asarray(spans_m, float), np.asarray(counts, float)
    if len(spans_m) == 0 or counts.sum() <= 0:
        raise ValueError("no runs")
    return {"rmse_floor_mm": 1e3 * float(np.sqrt(np.sum(counts * spans_m ** 2 / 12) / counts.sum())),
            "max_floor_mm": 1e3 * float(spans_m.max() / 2),
            "mean_run_mm": 1e3 * float(np.sum(counts * spans_m) / counts.sum())}


def information_floor(fixation_m: float, lines: int = 20, step_m: float = 0.001, seed: int = 0,
                      modality: str = "rgb") -> dict:
    """Render `lines` lines of h over the training range at step_m, each at a random theta, and
    return floor_from_runs of their runs of identical images (with the lines, step and renders
    made). modality: which image is compared ("rgb" or "depth")."""
    if lines < 1 or not 0 < step_m < X_RANGE_M:
        raise ValueError("lines must be >= 1 and step_m in (0, 0.6)")
    if modality not in ("rgb", "depth"):
        raise ValueError(f"modality must be rgb or depth, got {modality!r}")
    world, camera = CartpoleWorld(fixation_m=fixation_m), Camera(CameraConfig())
    rng = np.random.default_rng([seed, int(round(fixation_m * 100))])
    hs = np.arange(-X_RANGE_M, X_RANGE_M + step_m / 2, step_m)
    spans, counts = [], []
    try:
        for theta in rng.uniform(-THETA_RANGE_RAD, THETA_RANGE_RAD, lines):
            keys = []
            for h in hs:
                world.reset([float(h), 0.0, float(theta), 0.0])
                rgb, depth = camera.render(world.client)
                keys.append(hashlib.blake2b((rgb if modality == "rgb" else depth).tobytes(), digest_size=16).digest())
            for a, b in identical_runs(keys):
                # the run's poses reach half a step beyond its first and last sample
                z_lo = fixation_depth(hs[a] - step_m / 2, theta, fixation_m)
                z_hi = fixation_depth(hs[b] + step_m / 2, theta, fixation_m)
                spans.append(abs(z_hi - z_lo))
                counts.append(b - a + 1)
    finally:
        world.close()
    return {"fixation_m": float(fixation_m), "modality": modality, "lines": lines, "step_m": step_m,
            "renders": lines * len(hs), "runs": len(spans), **floor_from_runs(np.array(spans), np.array(counts))}
