"""The simulator without ROS: world, camera, episode rules and force checks in one object.

Both the sim node and the Gymnasium env drive this class, so the graph and the in-process
loop share one physics, one camera and one set of episode rules.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cartpole_sim.plant.camera import Camera, CameraConfig
from cartpole_sim.plant.episode import EpisodeRules
from cartpole_sim.plant.fixation import fixation_depth
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.physics import CartpoleWorld

OK, CLAMPED, REJECTED = "ok", "clamped", "rejected"


def check_force(force_n: float, limit_n: float, absurd_n: float) -> tuple[float, str]:
    """Validate a commanded force [N].

    Returns (force to apply, verdict): non-finite values and magnitudes above absurd_n are
    ``rejected`` (0 N is applied); values beyond the actuator limit are ``clamped`` to it.
    """
    try:
        f = float(force_n)
    except (TypeError, ValueError):
        return 0.0, REJECTED
    if not math.isfinite(f) or abs(f) > absurd_n:
        return 0.0, REJECTED
    if abs(f) > limit_n:
        return math.copysign(limit_n, f), CLAMPED
    return f, OK


@dataclass
class Frame:
    """What the sim shows at one control instant."""

    state: np.ndarray
    z_m: float
    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None


@dataclass
class Counters:
    forces_clamped: int = 0
    forces_rejected: int = 0


class Simulation:
    """A cartpole world with a camera, run episode by episode.

    render: which images observe() renders, a subset of {"depth", "rgb"} (one PyBullet call
    gives both, so asking for both costs no more than one).
    """

    def __init__(self, params: CartpoleParams = CartpoleParams(), fixation_m: float = 1.0,
                 camera: CameraConfig = CameraConfig(), rules: EpisodeRules = EpisodeRules(),
                 seed: int | None = None, substeps: int = 20, render=(),
                 absurd_force_n: float = 1e4) -> None:
        unknown = set(render) - {"depth", "rgb"}
        if unknown:
            raise ValueError(f"render may hold 'depth' and 'rgb', got {sorted(unknown)}")
        self.world = CartpoleWorld(params, fixation_m, substeps)
        self.camera = Camera(camera, seed=None if seed is None else seed + 1)
        self.rules = rules
        self.render = frozenset(render)
        self.absurd_force_n = float(absurd_force_n)
        self.rng = np.random.default_rng(seed)
        self.counters = Counters()
        self.last_verdict = OK
        self.last_force_n = 0.0  # force applied over the last step [N]
        self.state = self.world.state()
        self.steps = 0  # steps survived in the current episode
        self.episode = 0  # index of the current episode, 1-based once started

    @property
    def params(self) -> CartpoleParams:
        return self.world.params

    @property
    def fixation_m(self) -> float:
        return self.world.fixation_m

    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)
        self.camera.rng = np.random.default_rng(None if seed is None else seed + 1)

    def start_episode(self, state=None) -> np.ndarray:
        """Reset to `state` or to a draw from the episode rules' initial distribution."""
        if state is None:
            state = self.rules.initial_state(self.rng)
        self.state = self.world.reset(state)
        self.steps = 0
        self.last_force_n = 0.0
        self.episode += 1
        return self.state

    def observe(self) -> Frame:
        rgb = depth = None
        if self.render:
            rgb, depth = self.camera.render(self.world.client)
            if "rgb" not in self.render:
                rgb = None
            if "depth" not in self.render:
                depth = None
        z = fixation_depth(self.state[0], self.state[2], self.fixation_m)
        return Frame(self.state.copy(), z, rgb, depth)

    def apply(self, force_n: float) -> tuple[float, str]:
        """check_force against this sim's limits, counting the verdict."""
        f, verdict = check_force(force_n, self.params.force_limit_n, self.absurd_force_n)
        if verdict == CLAMPED:
            self.counters.forces_clamped += 1
        elif verdict == REJECTED:
            self.counters.forces_rejected += 1
        self.last_verdict = verdict
        return f, verdict

    def step(self, force_n: float) -> str | None:
        """Apply a checked force for one period. Returns the end reason, or None."""
        f, _ = self.apply(force_n)
        self.last_force_n = f
        self.state = self.world.step(f)
        if self.rules.failure(self.state) is None:
            self.steps += 1
        return self.rules.end_reason(self.state, self.steps)

    def close(self) -> None:
        self.world.close()
