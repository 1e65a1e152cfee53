"""The perception CNN of the paper's Appendix G, for depth (1 channel) or RGB (3 channels).

conv 32 -> 64 -> 128 -> 256 (3x3, stride 2, padding 1, ReLU each), then 1024 -> 64 -> 1.
Appendix G does not say how a 120 x 100 image becomes the 1024 inputs of the first linear
layer: four stride-2 convolutions leave 256 x 8 x 7; an adaptive average pool to 2 x 2 gives
256 x 2 x 2 = 1024 for any input size, and keeps one architecture for both modalities.

Inputs are normalized by ``preprocess``: depth [m] -> (min(depth, FAR) - CAMERA_DISTANCE) / 1 m,
with no return (+inf) mapped to FAR; RGB uint8 -> [0, 1]. The output is z [m]: the last layer
predicts (z - z_offset) / z_scale, two buffers set from the training labels (``set_output_scale``)
and saved with the weights, so the network's own output is of order one.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from cartpole_sim.camera import CameraConfig

MODALITIES = {"depth": 1, "rgb": 3}
FAR_M = 5.0  # depth beyond this (and no return) reads as FAR_M


class FixationCNN(nn.Module):
    def __init__(self, modality: str = "depth") -> None:
        super().__init__()
        if modality not in MODALITIES:
            raise ValueError(f"modality must be one of {tuple(MODALITIES)}, got {modality!r}")
        self.modality = modality
        chans = [MODALITIES[modality], 32, 64, 128, 256]
        layers: list[nn.Module] = []
        for c_in, c_out in zip(chans, chans[1:]):
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.ReLU()]
        self.features = nn.Sequential(*layers, nn.AdaptiveAvgPool2d((2, 2)), nn.Flatten())
        self.head = nn.Sequential(nn.Linear(1024, 64), nn.ReLU(), nn.Linear(64, 1))
        self.register_buffer("z_offset", torch.tensor(0.0))
        self.register_buffer("z_scale", torch.tensor(1.0))

    def set_output_scale(self, z: np.ndarray) -> None:
        """Centre and scale the output on training labels z [m]."""
        self.z_offset.fill_(float(np.mean(z)))
        self.z_scale.fill_(float(max(np.std(z), 1e-6)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, C, H, W) preprocessed images -> (N,) fixation depths z [m]."""
        return self.z_offset + self.z_scale * self.head(self.features(x)).squeeze(-1)


def preprocess(images: np.ndarray, modality: str, camera: CameraConfig = CameraConfig()) -> torch.Tensor:
    """Batch (N, H, W) depth [m] or (N, H, W, 3) uint8 RGB -> float tensor (N, C, H, W)."""
    if modality == "depth":
        d = np.minimum(np.nan_to_num(images, nan=FAR_M, posinf=FAR_M), FAR_M)
        return torch.from_numpy(((d - camera.distance_m) / 1.0).astype(np.float32)).unsqueeze(1)
    if modality == "rgb":
        return torch.from_numpy(images.astype(np.float32) / 255.0).permute(0, 3, 1, 2).contiguous()
    raise ValueError(f"modality must be one of {tuple(MODALITIES)}, got {modality!r}")
