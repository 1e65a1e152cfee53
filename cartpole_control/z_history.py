"""The SAC agent's observation (paper Sec. 3.2): the last H fixation estimates, newest last.

One class for the training env and the controller node, so both build the observation the
same way: zeros before an episode's first frame, cleared at every episode start.
"""
from __future__ import annotations

import numpy as np

HISTORY = 200  # H, paper Sec. 3.2


class ZHistory:
    def __init__(self, length: int = HISTORY) -> None:
        if length < 1:
            raise ValueError(f"history length must be >= 1, got {length}")
        self.buf = np.zeros(length, np.float32)

    def clear(self) -> None:
        self.buf[:] = 0.0

    def push(self, z_m: float) -> np.ndarray:
        """Append z [m], drop the oldest; returns the observation (a view: copy to keep it)."""
        self.buf[:-1] = self.buf[1:]
        self.buf[-1] = z_m
        return self.buf
