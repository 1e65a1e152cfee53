"""Head-on RealSense D415-like pinhole camera rendered with PyBullet's TinyRenderer.

The camera sits on the track axis at x = -distance_m, height_m above the track, and looks
along +x, so the optical axis is parallel to the track: image depth (distance along the
optical axis, REP 118) of a point is its x coordinate plus distance_m. The fixation depth z
the perception estimates is therefore depth - distance_m (minus the pole's radius for the
pole's visible front surface).

Frames are rendered at 160 x 120 with the D415's 69.4 deg horizontal field of view and the
central 100 columns are kept, as the original did: images are 120 high x 100 wide. Depth is
float32 metres with +inf where nothing is hit (REP 118: no return); RGB is uint8 rgb8.
Optical frame (REP 103): z forward (= world +x), x right (= world -y), y down (= world -z).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

D415_HFOV_DEG = 69.4


@dataclass(frozen=True)
class CameraConfig:
    render_width: int = 160
    render_height: int = 120
    crop_width: int = 100
    hfov_deg: float = D415_HFOV_DEG
    distance_m: float = 2.5  # from the track origin, along -x
    height_m: float = 0.7  # above the track
    near_m: float = 0.1
    far_m: float = 10.0
    depth_noise_std_m: float = 0.0
    rgb_noise_std: float = 0.0  # in 0..255 intensity units
    shadows: bool = False

    def __post_init__(self) -> None:
        if not 0 < self.crop_width <= self.render_width:
            raise ValueError("crop_width must be in (0, render_width]")
        if self.depth_noise_std_m < 0 or self.rgb_noise_std < 0:
            raise ValueError("noise standard deviations must be >= 0")

    @property
    def fx(self) -> float:
        """Focal length in pixels (square pixels: fy = fx)."""
        return (self.render_width / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2 * math.atan((self.render_height / 2) / self.fx))

    @property
    def crop_offset(self) -> int:
        return (self.render_width - self.crop_width) // 2

    @property
    def width(self) -> int:
        return self.crop_width

    @property
    def height(self) -> int:
        return self.render_height

    @property
    def K(self) -> np.ndarray:
        """Intrinsics of the cropped image, pixel centres at integer coordinates (ROS)."""
        cx = self.render_width / 2 - 0.5 - self.crop_offset
        cy = self.render_height / 2 - 0.5
        return np.array([[self.fx, 0, cx], [0, self.fx, cy], [0, 0, 1.0]])

    def project(self, point_world) -> tuple[float, float, float]:
        """(u, v, depth) of a world point in the cropped image (u right, v down)."""
        x, y, z = (float(c) for c in point_world)
        depth = x + self.distance_m
        K = self.K
        u = K[0, 2] + K[0, 0] * (-y) / depth
        v = K[1, 2] + K[1, 1] * (self.height_m - z) / depth
        return u, v, depth


class Camera:
    """Renders (rgb, depth) of a PyBullet client through a CameraConfig."""

    def __init__(self, config: CameraConfig = CameraConfig(), seed: int | None = None) -> None:
        self.config = c = config
        self.rng = np.random.default_rng(seed)
        eye = [-c.distance_m, 0.0, c.height_m]
        self._view = p.computeViewMatrix(eye, [eye[0] + 1.0, 0.0, c.height_m], [0, 0, 1])
        self._proj = p.computeProjectionMatrixFOV(c.vfov_deg, c.render_width / c.render_height,
                                                  c.near_m, c.far_m)

    def render(self, client: int) -> tuple[np.ndarray, np.ndarray]:
        """Return (rgb uint8 HxWx3, depth float32 HxW metres) of the cropped view."""
        c = self.config
        _, _, rgba, zbuf, _ = p.getCameraImage(
            c.render_width, c.render_height, self._view, self._proj,
            shadow=int(c.shadows), renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=client)
        cols = slice(c.crop_offset, c.crop_offset + c.crop_width)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(c.render_height, c.render_width, 4)
        zbuf = np.asarray(zbuf, dtype=np.float64).reshape(c.render_height, c.render_width)
        rgb = np.ascontiguousarray(rgba[:, cols, :3])
        zbuf = zbuf[:, cols]
        # OpenGL depth buffer -> metric depth along the optical axis.
        depth = c.far_m * c.near_m / (c.far_m - (c.far_m - c.near_m) * zbuf)
        depth = depth.astype(np.float32)
        depth[zbuf >= 1.0 - 1e-7] = np.inf
        if c.depth_noise_std_m > 0:
            finite = np.isfinite(depth)
            depth[finite] += self.rng.normal(0, c.depth_noise_std_m, finite.sum()).astype(np.float32)
        if c.rgb_noise_std > 0:
            noisy = rgb.astype(np.float32) + self.rng.normal(0, c.rgb_noise_std, rgb.shape)
            rgb = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        return rgb, depth
