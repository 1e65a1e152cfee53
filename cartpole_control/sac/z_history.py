"""The SAC agent's observation (paper Sec. 3.2): the last H fixation estimates, newest last.

One class for the training env and the controller node, so both build the observation the
same way. Cleared at every episode start; the episode's first z then fills the whole history
(as if the pole had stood still before the first frame). The paper does not say how its
buffer starts; zeros would put a step of the size of z itself into the newest differences for
the first steps of every episode, which is what the policy's input layer (z_features.py) reads.
"""
from __future__ import annotations

import numpy as np

HISTORY = 200  # H, paper Sec. 3.2


class ZHistory:
    def __init__(self, length: int = HISTORY) -> None:
        if length < 1:
            raise ValueError(f"history length must be >= 1, got {length}")
        self.buf = np.zeros(length, np.float32)
        self.empty = True

    def clear(self) -> None:
        self.empty = True  # the next push fills the whole history

    def push(self, z_m: float) -> np.ndarray:
        """Append z [m], drop the oldest (the first z after a clear fills the history);
        returns the observation (a view: copy to keep it)."""
        if self.empty:
            self.buf[:] = z_m
            self.empty = False
        else:
            self.buf[:-1] = self.buf[1:]
            self.buf[-1] = z_m
        return self.buf


class ForceHistory:
    """The last K forces the policy sent, as fractions of the force limit, newest last.

    The optional second entry of the SAC observation (ablation (a) of the SAC issue: the
    information an H-infinity controller's state carries besides the z history). Zeros after
    a clear: no force acts before an episode's first frame (the sim resets it to 0 N)."""

    def __init__(self, length: int) -> None:
        if length < 1:
            raise ValueError(f"force history length must be >= 1, got {length}")
        self.buf = np.zeros(length, np.float32)

    def clear(self) -> None:
        self.buf[:] = 0.0

    def push(self, fraction: float) -> np.ndarray:
        """Append a force [fraction of the limit, in [-1, 1]]; returns the history (a view)."""
        self.buf[:-1] = self.buf[1:]
        self.buf[-1] = fraction
        return self.buf
