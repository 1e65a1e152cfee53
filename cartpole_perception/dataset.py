"""Perception datasets: sim images labelled with the fixation depth z = h + l0 sin(theta).

Poses are drawn uniformly over |h| <= 0.6 m, |theta| <= 15 deg (paper Sec. 3.2) from a seeded
generator. Images are stored in shards of compressed .npz (depth as uint16 tenths of a
millimetre, 0 = no return; RGB as uint8), with the settings in ``settings.json`` beside them.
Generation resumes: finished shards are kept and the generator state is derived from the
shard index, so a resumed dataset equals an uninterrupted one.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
from tqdm import tqdm

from cartpole_sim.plant.camera import Camera, CameraConfig
from cartpole_sim.plant.fixation import fixation_depth
from cartpole_sim.plant.physics import CartpoleWorld

from cartpole_perception.cnn import MODALITIES

DEPTH_UNIT_M = 1e-4  # uint16 depth in tenths of a millimetre: up to 6.5535 m
X_RANGE_M, THETA_RANGE_RAD = 0.6, math.radians(15.0)


def encode_depth(depth: np.ndarray) -> np.ndarray:
    finite = np.isfinite(depth)
    out = np.zeros(depth.shape, np.uint16)
    out[finite] = np.clip(np.rint(depth[finite] / DEPTH_UNIT_M), 1, 65535)
    return out


def decode_depth(raw: np.ndarray) -> np.ndarray:
    d = raw.astype(np.float32) * DEPTH_UNIT_M
    d[raw == 0] = np.inf
    return d


def generate(out_dir: str, fixation_m: float, modality: str, n: int, seed: int = 0,
             shard_size: int = 2000, progress: bool = True) -> dict:
    """Render n labelled images into out_dir (resuming what is there); returns the settings."""
    if modality not in MODALITIES:
        raise ValueError(f"modality must be one of {tuple(MODALITIES)}, got {modality!r}")
    settings = {"fixation_m": float(fixation_m), "modality": modality, "n": int(n), "seed": int(seed),
                "shard_size": int(shard_size), "x_range_m": X_RANGE_M, "theta_range_rad": THETA_RANGE_RAD,
                "depth_unit_m": DEPTH_UNIT_M}
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "settings.json")
    if os.path.exists(path):
        with open(path) as f:
            old = json.load(f)
        if old != settings:
            raise ValueError(f"{out_dir} holds a dataset with other settings: {old}")
    with open(path, "w") as f:
        json.dump(settings, f, indent=1)
    world = CartpoleWorld(fixation_m=fixation_m)
    camera = Camera(CameraConfig())
    shards = math.ceil(n / shard_size)
    bar = tqdm(total=n, desc=f"{modality} l0={fixation_m}", disable=not progress, unit="img")
    for s in range(shards):
        count = min(shard_size, n - s * shard_size)
        shard = os.path.join(out_dir, f"shard_{s:04d}.npz")
        if os.path.exists(shard):
            bar.update(count)
            continue
        rng = np.random.default_rng([seed, s])
        x = rng.uniform(-X_RANGE_M, X_RANGE_M, count)
        th = rng.uniform(-THETA_RANGE_RAD, THETA_RANGE_RAD, count)
        images = []
        for xi, ti in zip(x, th):
            world.reset([xi, 0.0, ti, 0.0])
            rgb, depth = camera.render(world.client)
            images.append(encode_depth(depth) if modality == "depth" else rgb)
            bar.update(1)
        z = np.array([fixation_depth(xi, ti, fixation_m) for xi, ti in zip(x, th)], np.float32)
        tmp = shard + ".tmp.npz"
        np.savez_compressed(tmp, images=np.stack(images), z=z, x=x.astype(np.float32),
                            theta=th.astype(np.float32))
        os.replace(tmp, shard)  # a shard is there whole or not at all
    bar.close()
    world.close()
    return settings


def load(out_dir: str) -> tuple[np.ndarray, np.ndarray, dict]:
    """(images as the camera gives them, z [m], settings) of a generated dataset."""
    with open(os.path.join(out_dir, "settings.json")) as f:
        settings = json.load(f)
    shards = sorted(f for f in os.listdir(out_dir) if f.startswith("shard_") and f.endswith(".npz")
                    and ".tmp" not in f)
    parts = [np.load(os.path.join(out_dir, f)) for f in shards]
    images = np.concatenate([p["images"] for p in parts])
    z = np.concatenate([p["z"] for p in parts])
    if settings["modality"] == "depth":
        images = decode_depth(images)
    return images, z, settings
