"""The sim's watchdog: every timeout of the loop, checked on a timer, without ROS.

Checked in this order at every call of ``Watchdog.check`` (the node calls it every 50 ms):

1. start-up (before the first episode): once the graph is assembled the episodes start
   (``started``); if it is not within ``startup_s``, the sim gives up (exit code 3).
2. an unacknowledged start is published again every ``start_repeat_s``
   (``repeat_start``), in case the event or an ack went out before both ends had matched;
3. after ``ack_s`` without every ack (``startup_s`` for episode 1, which may wait for
   slow-starting nodes as long as the start-up does) the sim goes on (``unacked_start``);
4. at the end of the run, recorders that do not hold everything within ``ack_s`` are given
   up on and the sim stops (``drain_timeout``);
5. a frame held back for a lagging recorder for ``ack_s`` is published: the recorder is
   declared stalled and no frame waits for it until it catches up (``recorder_stall``);
6. lockstep: a frame without its force after the LockstepWait's ``timeout_s`` is stepped
   with 0 N (``lockstep_timeout``); before that, every ``resend_s`` without it, it is
   published again (``resend_frame``, counted as ``frames_resent``).

The watchdog changes the plain parts' state and counts; what touches the graph (publishing,
logging, stopping) it asks of ``WatchdogActions``, which the node implements. Times are
wall-clock seconds of a monotonic clock.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from cartpole_sim.runtime.handshake import EpisodeHandshake
from cartpole_sim.runtime.loop_stats import LoopStats
from cartpole_sim.runtime.recorder_flow import RecorderFlow
from cartpole_sim.runtime.stepping import LockstepWait

START_REPEAT_S = 0.5  # an unacknowledged episode start is published again after this

# The branches of Watchdog.check, as it reports them.
STARTED, STARTUP_TIMEOUT = "started", "startup_timeout"
REPEAT_START, UNACKED_START = "repeat_start", "unacked_start"
DRAIN_TIMEOUT, RECORDER_STALL, LOCKSTEP_TIMEOUT = "drain_timeout", "recorder_stall", "lockstep_timeout"
RESEND_FRAME = "resend_frame"


@dataclass(frozen=True)
class Timeouts:
    """The watchdog's limits [s]."""

    startup_s: float  # for the graph to assemble, and for the first episode's acks
    ack_s: float  # for the acks of every later start, a held frame, the final drain
    start_repeat_s: float = START_REPEAT_S  # between publications of an unanswered start

    def ack_timeout_s(self, episode: int) -> float:
        """How long the start of `episode` (1-based) waits for its acks."""
        return self.startup_s if episode == 1 else self.ack_s


class WatchdogActions(Protocol):
    """What the watchdog asks of the node."""

    def graph_ready(self) -> bool:
        """Every expected controller, recorder and reader is matched to the sim."""

    def start_episodes(self) -> None:
        """The graph is assembled: start the first episode."""

    def give_up_startup(self) -> None:
        """The graph did not assemble within the start-up timeout: stop with exit code 3."""

    def repeat_start(self) -> None:
        """Publish the current episode's start again."""

    def go_on_unacked(self, timeout_s: float) -> None:
        """Not every node acknowledged the start within `timeout_s`: publish the first frame."""

    def stop_draining(self) -> None:
        """The recorders did not catch up at the end of the run: stop anyway."""

    def go_on_without_recorder(self) -> None:
        """A recorder is stalled: publish the frame held back for it."""

    def resend_frame(self, stamp_ns: int) -> None:
        """Frame `stamp_ns` has waited `resend_s` for its force: publish it again, unchanged."""

    def step_without_force(self, stamp_ns: int) -> None:
        """Frame `stamp_ns` got no force in time: step it with 0 N."""


class Watchdog:
    """Checks the loop's timeouts against the plain parts (lockstep: None in realtime)."""

    def __init__(self, timeouts: Timeouts, handshake: EpisodeHandshake, flow: RecorderFlow,
                 lockstep: LockstepWait | None, stats: LoopStats, begin_s: float) -> None:
        self.timeouts = timeouts
        self.handshake = handshake
        self.flow = flow
        self.lockstep = lockstep
        self.stats = stats
        self.begin_s = begin_s  # when the node came up
        self.started = False  # the graph was assembled and the episodes began

    def check(self, now_s: float, episode: int, done: bool, act: WatchdogActions) -> list[str]:
        """Run every check due at `now_s` for the current `episode` (1-based; `done`: the run
        is over); returns the branches taken, in order."""
        if not self.started:
            return self._check_startup(now_s, act)
        fired = []
        t = self.timeouts
        if self.handshake.repeat_due(now_s, t.start_repeat_s):
            fired.append(REPEAT_START)
            act.repeat_start()
        ack_timeout_s = t.ack_timeout_s(episode)
        if self.handshake.overdue(now_s, ack_timeout_s):
            fired.append(UNACKED_START)
            self.stats.count("unacked_starts")
            act.go_on_unacked(ack_timeout_s)
        if not done and self.flow.drain_overdue(now_s, t.ack_s):
            fired.append(DRAIN_TIMEOUT)
            act.stop_draining()
        if self.flow.stall_due(now_s, t.ack_s):
            fired.append(RECORDER_STALL)
            self.stats.count("recorder_stalls")
            self.flow.declare_stall()
            act.go_on_without_recorder()
        if self.lockstep is not None and self.lockstep.overdue(now_s):
            fired.append(LOCKSTEP_TIMEOUT)
            self.stats.count("lockstep_timeouts")
            act.step_without_force(self.lockstep.give_up())
        elif self.lockstep is not None and self.lockstep.resend_due(now_s):
            fired.append(RESEND_FRAME)
            self.stats.count("frames_resent")
            act.resend_frame(self.lockstep.resent(now_s))
        return fired

    def _check_startup(self, now_s: float, act: WatchdogActions) -> list[str]:
        if act.graph_ready():
            self.started = True
            self.stats.first_frame_s = now_s
            act.start_episodes()
            return [STARTED]
        if now_s - self.begin_s > self.timeouts.startup_s:
            act.give_up_startup()
            return [STARTUP_TIMEOUT]
        return []
