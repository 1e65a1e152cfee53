"""Flow control between a lockstep sim and its recorders (protocol.py, "Flow control"), without ROS.

The sim counts what it publishes per topic; each recorder reports what it has written
(``progress`` events). While a recorder is more than ``window_frames`` frames behind, the sim
holds its next frame back, so the recorder's queues never overflow. A recorder silent for too
long (the watchdog decides) is declared stalled: frames go on without waiting for it until it
catches up again. At the end of the run the sim drains: it waits until the recorders hold every
message it published. Times are wall-clock seconds; counts are messages.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ProgressOutcome:
    """What a recorder's progress report changed."""

    recovered: bool  # a stalled recorder caught up: frames are held for it again
    release_frame: bool  # the frame held back for the recorders may go out now
    drained: bool  # draining, and the recorders now hold everything the sim published


class RecorderFlow:
    """Published and recorded counts, the held frame, the stall and the final drain.

    ``recorders``: how many recorders the sim expects (0: no flow control, no drain);
    ``window_frames``: frames of ``frames_topic`` (one message a frame) a recorder may lag.
    """

    def __init__(self, recorders: int, window_frames: int, frames_topic: str) -> None:
        self.recorders = recorders
        self.window_frames = window_frames
        self.frames_topic = frames_topic
        self.published: dict[str, int] = {}  # messages the sim published per topic
        self.recorded: dict[str, dict[str, int]] = {}  # recorder name -> messages it wrote per topic
        self.held = False  # a frame is held back for a lagging recorder
        self.held_since_s = 0.0
        self.stalled = False  # a recorder fell silent: frames go on without waiting for it
        self.draining = False  # episodes done; waiting for the recorders to hold everything
        self.drain_since_s = 0.0

    # ---- counts ----------------------------------------------------------------------------
    def count(self, topic: str) -> None:
        """The sim published one message on `topic`."""
        self.published[topic] = self.published.get(topic, 0) + 1

    def recorded_counts(self, topic: str) -> list[int]:
        """Messages of `topic` each expected recorder has written (0 if not heard from)."""
        counts = [c.get(topic, 0) for c in self.recorded.values()]
        return counts + [0] * max(0, self.recorders - len(counts))

    def caught_up(self) -> bool:
        """No recorder is more than the window behind on the frames topic."""
        published = self.published.get(self.frames_topic, 0)
        return min(self.recorded_counts(self.frames_topic), default=published) >= published - self.window_frames

    def holds_everything(self) -> bool:
        """Every recorder holds every message the sim published."""
        return all(min(self.recorded_counts(t), default=n) >= n for t, n in self.published.items())

    def missing(self) -> dict[str, int]:
        """Per topic, messages published that the recorders' last progress does not hold
        (the least-advanced recorder's view); {} without recorders."""
        if not self.recorders:
            return {}
        return {t: n - min(self.recorded_counts(t)) for t, n in self.published.items()}

    # ---- holding frames --------------------------------------------------------------------
    def hold_next_frame(self, now_s: float) -> bool:
        """Whether the frame about to be published must wait for the recorders; if so it is
        held from `now_s` [s] until progress releases it or the watchdog declares a stall."""
        if not self.recorders or self.stalled or self.caught_up():
            return False
        self.held, self.held_since_s = True, now_s
        return True

    def stall_due(self, now_s: float, timeout_s: float) -> bool:
        """A frame has been held for the recorders more than `timeout_s` [s]."""
        return self.held and now_s - self.held_since_s > timeout_s

    def declare_stall(self) -> None:
        """Stop waiting for a silent recorder: the held frame goes out, and no frame is held
        until the recorders have caught up again."""
        self.held, self.stalled = False, True

    def progress(self, node: str, counts: dict[str, int]) -> ProgressOutcome:
        """Recorder `node` has written `counts` messages per topic."""
        self.recorded[node] = counts
        recovered = self.stalled and self.caught_up()
        if recovered:
            self.stalled = False
        release = self.held and self.caught_up()
        if release:
            self.held = False
        return ProgressOutcome(recovered, release, self.draining and self.holds_everything())

    # ---- the end of the run ----------------------------------------------------------------
    def begin_drain(self, now_s: float) -> bool:
        """The episodes are done at `now_s` [s]: True if the sim must wait for the recorders
        (it expects some and they do not yet hold everything), False if it may stop now."""
        if not self.recorders or self.draining:
            return False
        self.draining, self.drain_since_s = True, now_s
        return not self.holds_everything()

    def drain_overdue(self, now_s: float, timeout_s: float) -> bool:
        """The recorders have not caught up within `timeout_s` [s] of the end of the episodes."""
        return self.draining and now_s - self.drain_since_s > timeout_s
