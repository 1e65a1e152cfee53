"""The perception map without ROS: a frame (true state, depth or RGB image) -> z [m].

One class for the perception node, the in-process evaluation (bisection of the stabilized
angle) and the training envs, so what is evaluated is what the graph deploys. torch (and the
CNN module) is imported only by the image sensors: a true-z graph's perception node starts
about 2 s sooner without it.
"""
from __future__ import annotations

import os
import time

import numpy as np

from cartpole_sim.plant.camera import CameraConfig
from cartpole_sim.cells import SENSORS, cell_name
MODEL_DIR = os.path.join(os.path.dirname(__file__), "models")


def model_path(sensor: str, fixation_m: float) -> str:
    """The shipped CNN of (sensor, l0): models/<sensor>_l0_<l0>.pt, one for both plants
    (cells.cell_name of the point mass: the camera sees the same geometry on either)."""
    return os.path.join(MODEL_DIR, cell_name(sensor, fixation_m) + ".pt")


def train_command(sensor: str, fixation_m: float) -> str:
    return f"python scripts/train_perception.py --fixations {fixation_m:g} --modalities {sensor}"


def load_model(sensor: str, fixation_m: float, path: str | None = None):
    """The trained CNN (cnn.FixationCNN) for (sensor, l0); FileNotFoundError naming the path and
    the command."""
    import torch

    from cartpole_perception.cnn import CnnSpec, FixationCNN

    path = path or model_path(sensor, fixation_m)
    if not os.path.exists(path):
        raise FileNotFoundError(
            f"no perception model for sensor={sensor} at l0={fixation_m:g}: {path} does not exist. "
            f"Train it with: {train_command(sensor, fixation_m)}")
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    if ckpt.get("modality") != sensor:
        raise ValueError(f"{path} is a {ckpt.get('modality')!r} model, not {sensor!r}")
    if abs(float(ckpt.get("fixation_m", -1)) - fixation_m) > 1e-6:
        raise ValueError(f"{path} was trained at l0={ckpt.get('fixation_m')}, not {fixation_m:g}")
    if "arch" not in ckpt:
        raise ValueError(f"{path} holds a CNN of the old architecture (four padded convolutions and an "
                         f"average pool), which this version cannot run. Retrain it with: "
                         f"{train_command(sensor, fixation_m)}")
    net = FixationCNN(sensor, CnnSpec.from_dict(ckpt["arch"]))
    net.load_state_dict(ckpt["state_dict"])
    net.eval()
    return net


class BadImage(ValueError):
    """An image of the wrong shape or type for the model."""


class FixationEstimator:
    """z [m] from a frame: ``true`` reads the state, ``depth``/``rgb`` run the CNN."""

    def __init__(self, sensor: str, fixation_m: float, camera: CameraConfig = CameraConfig(),
                 model_file: str | None = None) -> None:
        if sensor not in SENSORS:
            raise ValueError(f"sensor must be one of {SENSORS}, got {sensor!r}")
        self.sensor, self.fixation_m, self.camera = sensor, float(fixation_m), camera
        self.net = self.torch = None
        if sensor != "true":
            import torch

            from cartpole_perception.cnn import preprocess

            self.torch, self.preprocess = torch, preprocess
            # oneDNN's convolutions are faster on channels-last tensors at batch 1
            self.net = load_model(sensor, fixation_m, model_file).to(memory_format=torch.channels_last)
        self.shape = (camera.height, camera.width) if sensor == "depth" else (camera.height, camera.width, 3)
        self.dtype = np.float32 if sensor == "depth" else np.uint8
        self.infer_s_total, self.inferences = 0.0, 0

    def check(self, image: np.ndarray) -> np.ndarray:
        image = np.asarray(image)
        if image.shape != self.shape or image.dtype != self.dtype:
            raise BadImage(f"{self.sensor} image must be {self.shape} {np.dtype(self.dtype).name}, "
                           f"got {image.shape} {image.dtype.name}")
        return image

    def from_image(self, image: np.ndarray) -> float:
        """z [m] from one depth [m] or RGB image (BadImage if it does not fit the model)."""
        image = self.check(image)
        t0 = time.perf_counter()
        torch = self.torch
        with torch.inference_mode():
            x = self.preprocess(image[None], self.sensor, self.net.spec, self.camera)
            x = x.contiguous(memory_format=torch.channels_last)
            z = float(self.net(x)[0])
        self.infer_s_total += time.perf_counter() - t0
        self.inferences += 1
        return z

    def from_frame(self, frame) -> float:
        """z from a cartpole_sim.plant.simulation.Frame (true z, or its rendered image)."""
        if self.sensor == "true":
            return float(frame.z_m)
        return self.from_image(frame.depth if self.sensor == "depth" else frame.rgb)
