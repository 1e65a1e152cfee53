"""A controller that acts d control periods late: the second limit of issue 34 (item 3).

A real camera-and-CNN pipeline answers a frame or more after the frame was taken. Here that
latency is modelled at the controller's input: the force applied at frame k is the controller's
answer to the measurement of frame k - d (d whole periods of tau = 0.02 s). Before the first
delayed measurement arrives (frames 0 .. d-1 of an episode) nothing has been measured yet and
the cart gets 0 N; the controller's own state (an H-infinity controller's, SAC's histories)
starts with its first measurement, as it would on a real pipeline that comes up late.

For a linear controller K this is u = z^-d K y, the loop of the delayed plant z^-d P that the
delayed bound (synthesis/limits.py: sampled_bound) and the delay-aware H-infinity synthesis
(sysid/linear_model.py: LinearModel.with_input_delay) are computed on.

Frames are counted by their index in the episode (``act(measurement, frame)``), so a frame lost
in realtime mode shifts nothing: the measurement of frame k is used at frame k + d whatever
arrived in between; at a frame with no measurement due the last force is held (zero-order hold).
Without ``frame`` the calls are counted (lockstep: one call a frame).
"""
from __future__ import annotations

from collections import deque


class DelayedController:
    def __init__(self, inner, periods: int) -> None:
        if isinstance(periods, bool) or int(periods) != periods or periods < 0:
            raise ValueError(f"delay must be a whole number of periods >= 0, got {periods!r}")
        self.inner, self.periods = inner, int(periods)
        self.pending: deque = deque()  # (frame, measurement), oldest first
        self.calls = 0
        self.force = 0.0

    def reset(self) -> None:
        self.inner.reset()
        self.pending.clear()
        self.calls = 0
        self.force = 0.0

    def act(self, measurement, frame: int | None = None) -> float:
        """The force [N] at `frame` (default: the number of earlier calls since reset)."""
        k = self.calls if frame is None else int(frame)
        self.calls += 1
        if self.periods == 0:
            self.force = float(self.inner.act(measurement))
            return self.force
        self.pending.append((k, measurement))
        while self.pending and self.pending[0][0] <= k - self.periods:
            self.force = float(self.inner.act(self.pending.popleft()[1]))
        return self.force
