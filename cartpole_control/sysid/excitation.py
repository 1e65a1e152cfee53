"""Excitation: the identification input of Sec. 3.2 (u ~ U[-10, 10] N i.i.d., whatever is
measured), and a small probe added to a running controller's force, from which a closed loop
is identified (``ProbedController``, ``probe_sequence``; issue 34's data check)."""
from __future__ import annotations

import numpy as np


class ExcitationController:
    def __init__(self, seed: int = 0, amplitude_n: float = 10.0) -> None:
        if not amplitude_n > 0:
            raise ValueError(f"amplitude must be positive, got {amplitude_n!r}")
        self.rng = np.random.default_rng(seed)
        self.amplitude = float(amplitude_n)

    def reset(self) -> None:
        pass  # one stream over all episodes: a seed gives one reproducible dataset

    def act(self, measurement) -> float:
        return float(self.rng.uniform(-self.amplitude, self.amplitude))


def probe_sequence(seed: int, episode: int, steps: int, amplitude_n: float) -> np.ndarray:
    """The probe r [N] of the episode-th episode (1-based, as the sim numbers them): `steps`
    draws of U[-amplitude, amplitude] from a stream seeded by (seed, episode), so a bag's
    probe can be regenerated from its episode numbers and lengths."""
    return np.random.default_rng([int(seed), int(episode)]).uniform(-amplitude_n, amplitude_n, int(steps))


class ProbedController:
    """``inner``'s force plus a probe: u_k = clip(inner(y_k) + r_k, +-limit) with r the episode's
    probe_sequence. The k-th answer of an episode gets its k-th draw: in lockstep every frame is
    answered once, so a bag's forces and the regenerated probe line up frame by frame. Episodes
    are counted by reset() (the controller node resets once per episode start)."""

    def __init__(self, inner, amplitude_n: float, seed: int = 0, force_limit_n: float = 10.0) -> None:
        if not amplitude_n > 0:
            raise ValueError(f"probe amplitude must be positive, got {amplitude_n!r}")
        self.inner, self.amplitude, self.seed, self.limit = inner, float(amplitude_n), int(seed), float(force_limit_n)
        self.episode = 0
        self.rng = None

    def reset(self) -> None:
        self.inner.reset()
        self.episode += 1
        self.rng = np.random.default_rng([self.seed, self.episode])

    def act(self, measurement) -> float:
        if self.rng is None:
            self.reset()
        r = float(self.rng.uniform(-self.amplitude, self.amplitude))
        return float(np.clip(self.inner.act(measurement) + r, -self.limit, self.limit))
