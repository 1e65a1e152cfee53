"""When the sim steps and which force it accepts, in both modes, without ROS.

- ``FrameClock``: the sim time of the frames, one control period a step [ns].
- ``LockstepWait`` (mode lockstep): frame k awaits the force stamped with frame k's stamp; every
  ``resend_s`` without it the frame is published again (a message lost on any hop of the loop
  costs one resend, not the episode); after ``timeout_s`` the sim steps with 0 N.
- ``RealtimeSchedule`` (mode realtime): a step every period of wall time, deadline-driven, with
  the newest accepted force held (zero-order hold).

In both modes a force is accepted only for the frame it answers (lockstep: the frame awaiting
its force; realtime: the current frame, once); any other is counted by kind and changes
nothing the sim accepts next: ``stale_forces`` if stamped before the current frame,
``future_forces`` if after it. The one exception is a lockstep force repeating the one
accepted last, same stamp and value (the answer to a frame published again, whose first
answer came after all): ``repeated_forces``, harmless. Wall times are seconds of a monotonic
clock; stamps are ns.
"""
from __future__ import annotations

STALE, FUTURE, REPEATED = "stale_forces", "future_forces", "repeated_forces"
# A frame without its force is published again after this long [s]: well above the loop's
# worst latency seen under load (p99 13 ms, max 24 ms on 2 loaded cores), well below the timeout.
RESEND_S = 0.5


def misdirected(stamp_ns: int, now_ns: int) -> str:
    """The counter of a force stamped `stamp_ns` that answers no frame awaited at `now_ns`."""
    return FUTURE if stamp_ns > now_ns else STALE


class FrameClock:
    """Sim time of the current frame [ns], advanced by one control period per step."""

    def __init__(self, period_ns: int) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be positive, got {period_ns!r}")
        self.period_ns = period_ns
        self.now_ns = 0
        self.episode_start_ns = 0  # stamp of the current episode's first frame

    @property
    def period_s(self) -> float:
        """The control period [s]."""
        return self.period_ns / 1e9

    @property
    def steps(self) -> int:
        """Steps taken since the first frame (all episodes)."""
        return int(self.now_ns // self.period_ns)

    def advance(self) -> None:
        """One step: the next frame is one period later."""
        self.now_ns += self.period_ns

    def begin_episode(self) -> None:
        """The current frame is the first of a new episode."""
        self.episode_start_ns = self.now_ns


class LockstepWait:
    """Lockstep: the frame that awaits its force, since when, and the timeout [s].

    Delivery is at least once: a frame whose force has not come within ``resend_s`` is
    published again (same stamp, same data) until ``timeout_s`` after its first publication.
    The nodes downstream answer a repeated stamp with the answer they gave it (idempotent), so
    a resend changes nothing but the lost message; a force repeating the one accepted last is
    counted as ``repeated_forces`` and dropped."""

    def __init__(self, timeout_s: float, resend_s: float = RESEND_S) -> None:
        if not 0 < resend_s:
            raise ValueError(f"resend_s must be positive, got {resend_s!r}")
        self.timeout_s = timeout_s
        self.resend_s = resend_s
        self.awaiting_ns: int | None = None  # stamp of the frame awaiting its force
        self.published_s = 0.0  # wall time that frame was first published [s]
        self.sent_s = 0.0  # wall time it was last (re)published [s]
        self.accepted: tuple[int, float | None] | None = None  # (stamp [ns], force [N]) accepted last

    def frame_published(self, stamp_ns: int, now_s: float) -> None:
        """Frame `stamp_ns` went out at `now_s` [s]; it awaits its force."""
        self.awaiting_ns, self.published_s, self.sent_s = stamp_ns, now_s, now_s

    def admit(self, stamp_ns: int, now_ns: int, force: float | None = None) -> str | None:
        """None if a force [N] stamped `stamp_ns` answers the awaited frame (it is no longer
        awaited), else the counter it goes to: `REPEATED` for the force accepted last again
        (same stamp, same value), else `STALE` or `FUTURE`."""
        if stamp_ns != self.awaiting_ns:
            if (stamp_ns, force) == self.accepted:
                return REPEATED
            return misdirected(stamp_ns, now_ns)
        self.awaiting_ns, self.accepted = None, (stamp_ns, force)
        return None

    def resend_due(self, now_s: float) -> bool:
        """The awaited frame has gone `resend_s` [s] without its force since it was last sent."""
        return self.awaiting_ns is not None and now_s - self.sent_s > self.resend_s

    def resent(self, now_s: float) -> int:
        """The awaited frame was published again at `now_s` [s]; returns its stamp [ns]. The
        timeout still counts from its first publication."""
        self.sent_s = now_s
        return self.awaiting_ns

    def overdue(self, now_s: float) -> bool:
        """A frame has awaited its force more than `timeout_s` [s]."""
        return self.awaiting_ns is not None and now_s - self.published_s > self.timeout_s

    def give_up(self) -> int:
        """Stop waiting (the sim steps with 0 N); returns the stamp that was awaited [ns]."""
        stamp, self.awaiting_ns = self.awaiting_ns, None
        return stamp


class RealtimeSchedule:
    """Realtime: the deadline of the next step [s], the force held [N] and the frame it answered.

    Deadline-driven: the OS may wake the sim late, so every period whose deadline has passed is
    stepped (a deadline counts as reached half a period early, so a timer that fires a little
    early steps on time), and the sim keeps the period on average.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.next_deadline_s = 0.0
        self.held_force_n = 0.0  # zero-order hold
        self.answered_ns = -1  # stamp of the newest accepted force

    def begin_episode(self) -> None:
        """A new episode starts with 0 N held."""
        self.held_force_n = 0.0

    def phase(self, now_s: float) -> None:
        """The episode's first frame went out at `now_s` [s]: the first step is a period later."""
        self.next_deadline_s = now_s + self.period_s

    def admit(self, stamp_ns: int, now_ns: int) -> str | None:
        """None if a force stamped `stamp_ns` is the first answer to the current frame
        `now_ns` (it is recorded as answered), else the counter it goes to."""
        if stamp_ns != now_ns or stamp_ns == self.answered_ns:
            return misdirected(stamp_ns, now_ns)
        self.answered_ns = stamp_ns
        return None

    def hold(self, force_n: float) -> None:
        """Hold `force_n` [N] (already checked by the sim) until the next accepted force."""
        self.held_force_n = force_n

    def answered(self, now_ns: int) -> bool:
        """The current frame `now_ns` got its force."""
        return self.answered_ns == now_ns

    def next_step(self, now_s: float) -> float | None:
        """If a step is due at `now_s` [s], take its deadline and return how late it is [s]
        (>= 0); else None."""
        if now_s < self.next_deadline_s - self.period_s / 2:
            return None
        lag_s = max(0.0, now_s - self.next_deadline_s)
        self.next_deadline_s += self.period_s
        return lag_s
