"""The perception CNN: a stack of 3x3 stride-2 convolutions without padding, then 64 -> 1.

Two architectures, both from the paper (Appendix G and its code), told apart by ``CnnSpec``:

- ``paper_code``: what the paper's code ran (jingxixu/rl-vs-control, ``perception_model.py``):
  five convolutions, 32/64/128/256/256 channels, on the whole 120 x 100 image:
  120x100 -> 59x49 -> 29x24 -> 14x11 -> 6x5 -> 2x2, flatten 256 x 2 x 2 = 1024, then
  1024 -> 64 -> 1. Appendix G's text lists only four convolutions; the code is what produced
  the paper's numbers.
- ``roi`` (the default; see the README's Perception ablation for why): Appendix G's text as
  written, four convolutions 32/64/128/256, on the 94 x 32 region of interest where the cart and
  pole can appear (rows 26-119, columns 34-65 of the image): 94x32 -> 46x15 -> 22x7 -> 10x3 ->
  4x1, flatten 256 x 4 x 1 = 1024, then 1024 -> 64 -> 1. The camera looks along the track, so
  every pose of |h| <= 0.6 m, |theta| <= 15 deg, l0 <= 1 m projects into columns 41-59 and
  rows 27-119 (``test_perception.py`` renders the extreme poses to hold this); the other 91%
  of the pixels are background and carry no information. 5.6x fewer multiply-adds per image
  (6.4 M instead of 36 M for depth), 4.4x more images per second in training here
  (scripts/perception_ablation.py, README: Perception).

Inputs are normalized by ``preprocess``: depth [m] -> (min(depth, FAR) - camera distance) / 1 m,
with no return (+inf) mapped to FAR; RGB uint8 -> [0, 1] (one luminance channel for a spec of
colour "luma"); then cropped to the spec's region. ``roi_luma``, ``roi_bn`` (batch
normalization after each convolution) and ``roi_wide`` (twice the channels in the first three
convolutions) are the RGB study's changes of ``roi`` (reports/perception/rgb_study.md).
The output is z [m]: the last layer predicts (z - z_offset) / z_scale, two buffers set from the
training labels (``set_output_scale``) and saved with the weights, so the network's own output
is of order one.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from cartpole_sim.plant.camera import CameraConfig

MODALITIES = {"depth": 1, "rgb": 3}
COLOURS = ("native", "luma")
NORMS = ("none", "batch")
LUMA_WEIGHTS = (0.299, 0.587, 0.114)  # ITU-R BT.601, of R, G, B
FAR_M = 5.0  # depth beyond this (and no return) reads as FAR_M
IMAGE_HW = (120, 100)  # the camera's image, rows x columns (cartpole_sim.plant.camera)


@dataclass(frozen=True)
class CnnSpec:
    """Architecture and input region of a FixationCNN; saved in every checkpoint."""

    name: str
    channels: tuple[int, ...]  # output channels of each 3x3 stride-2 convolution
    rows: tuple[int, int]  # input region [start, stop) in image rows
    cols: tuple[int, int]  # input region [start, stop) in image columns
    colour: str = "native"  # RGB only: "native" (3 channels) or "luma" (one, ITU-R BT.601 weights)
    norm: str = "none"  # after each convolution: "none" or "batch" (BatchNorm2d)

    def __post_init__(self) -> None:
        if self.colour not in COLOURS or self.norm not in NORMS:
            raise ValueError(f"colour must be one of {COLOURS} and norm one of {NORMS}, "
                             f"got {self.colour!r}, {self.norm!r}")

    def in_channels(self, modality: str) -> int:
        """Channels the first convolution reads: the modality's, one for luma."""
        return 1 if modality == "rgb" and self.colour == "luma" else MODALITIES[modality]

    @property
    def input_hw(self) -> tuple[int, int]:
        return self.rows[1] - self.rows[0], self.cols[1] - self.cols[0]

    def feature_hw(self) -> tuple[int, int]:
        """Spatial size after the convolutions (no padding: n -> (n - 3) // 2 + 1)."""
        h, w = self.input_hw
        for _ in self.channels:
            h, w = (h - 3) // 2 + 1, (w - 3) // 2 + 1
        if h < 1 or w < 1:
            raise ValueError(f"input {self.input_hw} too small for {len(self.channels)} convolutions")
        return h, w

    @property
    def flat(self) -> int:
        h, w = self.feature_hw()
        return self.channels[-1] * h * w

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "CnnSpec":
        return cls(name=str(d["name"]), channels=tuple(int(c) for c in d["channels"]),
                   rows=tuple(int(r) for r in d["rows"]), cols=tuple(int(c) for c in d["cols"]),
                   colour=str(d.get("colour", "native")), norm=str(d.get("norm", "none")))


SPECS = {
    "paper_code": CnnSpec("paper_code", (32, 64, 128, 256, 256), (0, 120), (0, 100)),
    "roi": CnnSpec("roi", (32, 64, 128, 256), (26, 120), (34, 66)),
    # the RGB study's changes of the ROI network, one each (cartpole_perception/rgb_study.py)
    "roi_luma": CnnSpec("roi_luma", (32, 64, 128, 256), (26, 120), (34, 66), colour="luma"),
    "roi_bn": CnnSpec("roi_bn", (32, 64, 128, 256), (26, 120), (34, 66), norm="batch"),
    "roi_wide": CnnSpec("roi_wide", (64, 128, 256, 256), (26, 120), (34, 66)),
}
DEFAULT_ARCH = "roi"


class FixationCNN(nn.Module):
    def __init__(self, modality: str = "depth", spec: CnnSpec | str = DEFAULT_ARCH) -> None:
        super().__init__()
        if modality not in MODALITIES:
            raise ValueError(f"modality must be one of {tuple(MODALITIES)}, got {modality!r}")
        if isinstance(spec, str):
            if spec not in SPECS:
                raise ValueError(f"architecture must be one of {tuple(SPECS)}, got {spec!r}")
            spec = SPECS[spec]
        self.modality, self.spec = modality, spec
        chans = [spec.in_channels(modality), *spec.channels]
        layers: list[nn.Module] = []
        for c_in, c_out in zip(chans, chans[1:]):
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2)]
            layers += [nn.BatchNorm2d(c_out)] if spec.norm == "batch" else []
            layers += [nn.ReLU()]
        self.features = nn.Sequential(*layers, nn.Flatten())
        self.head = nn.Sequential(nn.Linear(spec.flat, 64), nn.ReLU(), nn.Linear(64, 1))
        self.register_buffer("z_offset", torch.tensor(0.0))
        self.register_buffer("z_scale", torch.tensor(1.0))

    def set_output_scale(self, z: np.ndarray) -> None:
        """Centre and scale the output on training labels z [m]."""
        self.z_offset.fill_(float(np.mean(z)))
        self.z_scale.fill_(float(max(np.std(z), 1e-6)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, C, H, W) preprocessed, cropped images -> (N,) fixation depths z [m]."""
        return self.z_offset + self.z_scale * self.head(self.features(x)).squeeze(-1)


def preprocess(images: np.ndarray, modality: str, spec: CnnSpec | str = DEFAULT_ARCH,
               camera: CameraConfig = CameraConfig()) -> torch.Tensor:
    """Batch (N, 120, 100) depth [m] or (N, 120, 100, 3) uint8 RGB -> float tensor (N, C, h, w)
    of the spec's input region."""
    spec = SPECS[spec] if isinstance(spec, str) else spec
    (r0, r1), (c0, c1) = spec.rows, spec.cols
    images = np.asarray(images)[:, r0:r1, c0:c1]
    if modality == "depth":
        d = np.minimum(np.nan_to_num(images, nan=FAR_M, posinf=FAR_M), FAR_M)
        return torch.from_numpy(((d - camera.distance_m) / 1.0).astype(np.float32)).unsqueeze(1)
    if modality == "rgb":
        x = images.astype(np.float32) / 255.0
        if spec.colour == "luma":
            return torch.from_numpy(x @ np.asarray(LUMA_WEIGHTS, np.float32)).unsqueeze(1)
        return torch.from_numpy(x).permute(0, 3, 1, 2).contiguous()
    raise ValueError(f"modality must be one of {tuple(MODALITIES)}, got {modality!r}")
