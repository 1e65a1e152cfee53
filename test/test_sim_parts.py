"""The sim node's plain parts, without ROS: the reset handshake, recorder flow control, both
stepping modes, the loop statistics and summary, and every branch and timeout of the watchdog.
Times are passed in explicitly (seconds of a monotonic clock), so nothing here sleeps."""
import json

import pytest

from cartpole_sim.runtime.handshake import REJECTION_KINDS, EpisodeHandshake
from cartpole_sim.runtime.loop_stats import COUNTERS, LoopStats, RunInfo, percentiles_ms, write_json
from cartpole_sim.runtime.recorder_flow import RecorderFlow
from cartpole_sim.runtime.stepping import FUTURE, REPEATED, STALE, FrameClock, LockstepWait, RealtimeSchedule, misdirected
from cartpole_sim.runtime.watchdog import (DRAIN_TIMEOUT, LOCKSTEP_TIMEOUT, RECORDER_STALL, REPEAT_START, RESEND_FRAME,
                                   STARTED,
                                   STARTUP_TIMEOUT, UNACKED_START, Timeouts, Watchdog)

CONTROLLER, RECORDER = "controller", "recorder"
FRAMES = "/cartpole/joint_states"
TAU_NS = 20_000_000


# ---- the reset handshake ----------------------------------------------------------------------
class Graph:
    """Stands in for the ROS graph query: node names per role, and how often it was asked."""

    def __init__(self, **nodes: list[str]) -> None:
        self.nodes = nodes
        self.asked = 0

    def __call__(self, role: str) -> list[str]:
        self.asked += 1
        return self.nodes.get(role, [])


def handshake(controllers: int = 1, recorders: int = 1, graph: Graph | None = None) -> EpisodeHandshake:
    graph = graph or Graph(controller=["hinf"], recorder=["rec"])
    return EpisodeHandshake({CONTROLLER: controllers, RECORDER: recorders}, graph)


def test_the_first_frame_waits_for_every_expected_node_of_every_role():
    h = handshake(controllers=2, recorders=1, graph=Graph(controller=["a", "b"], recorder=["rec"]))
    h.begin(10.0)
    assert h.awaiting and not h.complete
    assert h.ack(CONTROLLER, "a", 1, 1) and not h.complete
    assert h.ack(RECORDER, "rec", 1, 1) and not h.complete
    assert h.ack(CONTROLLER, "b", 1, 1) and h.complete
    h.end_wait()
    h.begin(11.0)  # the next episode forgets the old acks
    assert h.awaiting and not h.complete and h.acks == set()
    assert h.rejected == {k: 0 for k in REJECTION_KINDS}


def test_acks_are_checked_like_forces_and_rejections_counted_by_kind():
    graph = Graph(controller=["hinf"], recorder=["rec"])
    h = handshake(graph=graph)
    h.begin(0.0)
    assert not h.ack(CONTROLLER, "forger", 1, 1)  # not a publisher of forces
    assert not h.ack(RECORDER, "hinf", 1, 1)  # a controller claiming to be a recorder
    assert not h.ack("supervisor", "hinf", 1, 1)  # a role nobody acknowledges in
    assert not h.ack(CONTROLLER, "hinf", 2, 1)  # another episode
    assert h.ack(CONTROLLER, "hinf", 1, 1)
    assert not h.ack(CONTROLLER, "hinf", 1, 1)  # twice
    h.end_wait()
    assert not h.ack(RECORDER, "rec", 1, 1)  # after the first frame went out
    assert h.rejected == {"malformed": 0, "unknown_node": 3, "other_episode": 1, "duplicate": 2}
    assert h.acks == {(CONTROLLER, "hinf")}


def test_the_graph_is_asked_only_for_a_name_not_seen_in_that_role():
    graph = Graph(controller=["hinf"], recorder=["rec"])
    h = handshake(graph=graph)
    h.begin(0.0)
    assert h.plays_role("hinf", CONTROLLER) and graph.asked == 1
    assert h.plays_role("hinf", CONTROLLER) and graph.asked == 1
    assert not h.plays_role("forger", CONTROLLER) and graph.asked == 2
    assert not h.plays_role("hinf", "supervisor") and graph.asked == 2
    graph.nodes["controller"].append("late_joiner")  # discovered later: asked again, then known
    assert h.plays_role("late_joiner", CONTROLLER) and graph.asked == 3


def test_progress_counts_only_from_a_recorder_and_only_when_well_formed():
    h = handshake()
    assert h.progress(RECORDER, "rec", json.dumps({FRAMES: 12, "/clock": "12"})) == {FRAMES: 12, "/clock": 12}
    assert h.progress(RECORDER, "hinf", "{}") is None  # not a recorder
    for bad in ("not json", "[1, 2]", json.dumps({FRAMES: "many"}), "null"):
        assert h.progress(RECORDER, "rec", bad) is None, bad
    assert h.rejected == {"malformed": 4, "unknown_node": 1, "other_episode": 0, "duplicate": 0}


def test_an_unanswered_start_is_due_for_repeating_and_then_overdue():
    h = handshake()
    h.begin(100.0)
    h.start_published(100.0)
    assert not h.repeat_due(100.4, 0.5) and h.repeat_due(100.6, 0.5)
    h.start_published(100.6)
    assert not h.repeat_due(101.0, 0.5)
    assert not h.overdue(101.9, 2.0) and h.overdue(102.1, 2.0)  # from the first publication
    h.end_wait()
    assert not h.repeat_due(200.0, 0.5) and not h.overdue(200.0, 2.0)


# ---- recorder flow control ---------------------------------------------------------------------
def flow_with(published_frames: int, recorders: int = 1, window: int = 5) -> RecorderFlow:
    f = RecorderFlow(recorders, window, FRAMES)
    for _ in range(published_frames):
        f.count(FRAMES)
    return f


def test_a_recorder_not_heard_from_counts_as_having_recorded_nothing():
    f = flow_with(3, recorders=2)
    assert f.recorded_counts(FRAMES) == [0, 0]
    f.progress("rec1", {FRAMES: 3})
    assert f.recorded_counts(FRAMES) == [3, 0] and f.missing() == {FRAMES: 3}
    f.progress("rec2", {FRAMES: 2})
    assert f.missing() == {FRAMES: 1}


def test_a_frame_is_held_while_a_recorder_lags_more_than_the_window_and_released_by_progress():
    f = flow_with(5)
    assert not f.hold_next_frame(1.0)  # 5 behind: within the window
    f.count(FRAMES)
    assert f.hold_next_frame(2.0) and f.held and f.held_since_s == 2.0  # 6 behind
    out = f.progress("rec", {FRAMES: 0})
    assert f.held and not out.release_frame  # still behind
    out = f.progress("rec", {FRAMES: 1})
    assert out.release_frame and not f.held and not out.recovered and not out.drained


def test_without_recorders_no_frame_is_ever_held_and_nothing_is_missing():
    f = flow_with(1000, recorders=0)
    assert not f.hold_next_frame(0.0) and f.missing() == {}
    assert not f.begin_drain(0.0)  # nothing to wait for at the end


def test_a_stalled_recorder_is_not_waited_for_until_it_catches_up():
    f = flow_with(6)
    assert f.hold_next_frame(0.0)
    assert not f.stall_due(2.0, 2.0) and f.stall_due(2.01, 2.0)
    f.declare_stall()
    assert f.stalled and not f.held and not f.stall_due(100.0, 2.0)
    for _ in range(100):
        f.count(FRAMES)
    assert not f.hold_next_frame(3.0)  # 106 behind, but stalled: frames go on
    out = f.progress("rec", {FRAMES: 50})  # resumed, still far behind
    assert not out.recovered and f.stalled
    out = f.progress("rec", {FRAMES: 101})  # within the window again
    assert out.recovered and not f.stalled
    f.count(FRAMES)
    f.count(FRAMES)
    assert f.hold_next_frame(4.0)  # 7 behind: held for it again


def test_the_drain_waits_until_the_recorders_hold_everything_published():
    f = flow_with(3)
    f.count("/cartpole/episode")
    assert f.begin_drain(10.0) and f.draining
    assert not f.begin_drain(11.0) and f.drain_since_s == 10.0  # asked again (an interrupt): stop now
    assert not f.drain_overdue(12.0, 2.0) and f.drain_overdue(12.1, 2.0)
    assert not f.progress("rec", {FRAMES: 3}).drained  # the episode event is not in yet
    assert f.progress("rec", {FRAMES: 3, "/cartpole/episode": 1}).drained
    assert f.missing() == {FRAMES: 0, "/cartpole/episode": 0}


def test_a_drain_is_not_needed_when_the_recorders_already_hold_everything():
    f = flow_with(3)
    f.progress("rec", {FRAMES: 3})
    assert not f.begin_drain(0.0) and f.draining


# ---- stepping ------------------------------------------------------------------------------------
def test_the_frame_clock_advances_one_period_a_step():
    c = FrameClock(TAU_NS)
    assert c.period_s == 0.02 and c.steps == 0
    for _ in range(3):
        c.advance()
    c.begin_episode()
    assert c.now_ns == 3 * TAU_NS and c.episode_start_ns == 3 * TAU_NS and c.steps == 3
    with pytest.raises(ValueError):
        FrameClock(0)


def test_a_misdirected_force_is_stale_if_stamped_before_the_current_frame_else_future():
    assert misdirected(0, TAU_NS) == STALE and misdirected(TAU_NS, TAU_NS) == STALE
    assert misdirected(TAU_NS + 1, TAU_NS) == FUTURE and misdirected(2 * 10**18, TAU_NS) == FUTURE


def test_lockstep_accepts_only_the_force_of_the_awaited_frame_once():
    w = LockstepWait(timeout_s=1.0)
    assert w.admit(0, 0) == STALE  # nothing awaited yet
    w.frame_published(5 * TAU_NS, now_s=50.0)
    assert w.admit(4 * TAU_NS, 5 * TAU_NS) == STALE
    assert w.admit(6 * TAU_NS, 5 * TAU_NS) == FUTURE
    assert w.awaiting_ns == 5 * TAU_NS  # neither changed what is awaited
    assert w.admit(5 * TAU_NS, 5 * TAU_NS, force=1.5) is None and w.awaiting_ns is None
    assert w.admit(5 * TAU_NS, 5 * TAU_NS, force=1.5) == REPEATED  # the answer again: counted apart
    assert w.admit(5 * TAU_NS, 5 * TAU_NS, force=-2.0) == STALE  # another force for that frame
    w.frame_published(6 * TAU_NS, now_s=50.02)
    assert w.admit(5 * TAU_NS, 6 * TAU_NS, force=1.5) == REPEATED and w.admit(4 * TAU_NS, 6 * TAU_NS) == STALE


def test_lockstep_resends_an_unanswered_frame_every_resend_s_until_the_timeout():
    w = LockstepWait(timeout_s=1.0, resend_s=0.4)
    assert not w.resend_due(1e9)  # nothing awaited
    w.frame_published(7 * TAU_NS, now_s=50.0)
    assert not w.resend_due(50.4) and w.resend_due(50.41)
    assert w.resent(50.41) == 7 * TAU_NS and not w.resend_due(50.8) and w.resend_due(50.82)
    assert not w.overdue(51.0) and w.overdue(51.01)  # the timeout counts from the first publication
    assert w.admit(7 * TAU_NS, 7 * TAU_NS) is None and not w.resend_due(60.0)
    with pytest.raises(ValueError):
        LockstepWait(timeout_s=1.0, resend_s=0.0)


def test_lockstep_is_overdue_after_its_timeout_and_gives_up_the_awaited_stamp():
    w = LockstepWait(timeout_s=1.0)
    assert not w.overdue(1e9)  # nothing awaited
    w.frame_published(7 * TAU_NS, now_s=50.0)
    assert not w.overdue(51.0) and w.overdue(51.01)
    assert w.give_up() == 7 * TAU_NS and w.awaiting_ns is None and not w.overdue(100.0)


def test_realtime_accepts_the_current_frame_once_and_holds_it():
    r = RealtimeSchedule(period_s=0.02)
    now_ns = 3 * TAU_NS
    assert not r.answered(now_ns)
    assert r.admit(now_ns, now_ns) is None and r.answered(now_ns)
    r.hold(4.5)
    assert r.admit(now_ns, now_ns) == STALE  # the same frame twice
    assert r.admit(2 * TAU_NS, now_ns) == STALE and r.admit(10**18, now_ns) == FUTURE
    assert r.held_force_n == 4.5 and r.answered(now_ns)
    r.begin_episode()
    assert r.held_force_n == 0.0


def test_realtime_steps_every_passed_deadline_with_its_lag():
    r = RealtimeSchedule(period_s=0.02)
    r.phase(100.0)  # first step due at 100.02
    assert r.next_step(100.0099) is None
    assert r.next_step(100.0101) == 0.0  # half a period early counts as on time
    assert r.next_step(100.02) is None  # that deadline was taken; the next is 100.04
    lags = []
    while (lag := r.next_step(100.095)) is not None:  # woken late: 100.04, .06, .08 and .10 are due
        lags.append(lag)
    assert lags == pytest.approx([0.055, 0.035, 0.015, 0.0])
    assert r.next_deadline_s == pytest.approx(100.12)


# ---- loop statistics and the summary ---------------------------------------------------------
RUN = RunInfo(mode="lockstep", fixation_m=0.8, pole_model="point_mass", images=("rgb", "depth"))


def summary_of(stats: LoopStats, run: RunInfo = RUN, now_s: float = 110.0, steps: int = 750) -> dict:
    return stats.summary(now_s, run, steps, forces_clamped=2, forces_rejected=1,
                         handshakes_rejected={k: 0 for k in REJECTION_KINDS},
                         published={FRAMES: 752}, recorder_missing={FRAMES: 3})


def test_realtime_steps_count_missed_periods_and_late_commands():
    s = LoopStats()
    s.realtime_step(0.0, 0.02, answered=True)
    s.realtime_step(0.021, 0.02, answered=True)  # over a period late
    s.realtime_step(0.005, 0.02, answered=False)  # its frame got no force
    assert s.counters["missed_periods"] == 1 and s.counters["late_commands"] == 1
    assert s.lags_s == [0.0, 0.021, 0.005]


def test_the_summary_reports_episodes_rates_counters_and_latencies():
    s = LoopStats()
    s.first_frame_s = 100.0
    s.episode_began(100.5)
    for t in (100.5, 101.0):
        s.frame_published(t)
        s.force_accepted(t + 0.002)
    s.episode_ended(104.5, 1, 500, "max_steps")
    s.episode_began(105.0)
    s.episode_ended(106.0, 2, 250, "theta_limit")
    s.count("stale_forces")
    out = summary_of(s)
    assert list(out)[:12] == ["mode", "fixation", "pole_model", "images", "episodes", "mean_reward",
                              "success_rate", "steps", "wall_s", "steps_per_s", "forces_clamped",
                              "forces_rejected"]
    assert list(out)[12:12 + len(COUNTERS)] == list(COUNTERS)
    assert out["images"] == ["depth", "rgb"] and out["episodes"] == 2
    assert out["mean_reward"] == 375.0 and out["success_rate"] == 0.5
    assert out["wall_s"] == pytest.approx(10.0) and out["steps_per_s"] == pytest.approx(75.0)
    assert out["stepping_wall_s"] == pytest.approx(5.0)
    assert out["stale_forces"] == 1 and out["forces_clamped"] == 2 and out["recorder_missing"] == {FRAMES: 3}
    assert out["latency_ms"]["p50"] == pytest.approx(2.0) and out["latency_ms"]["mean"] == pytest.approx(2.0)
    assert out["results"][1] == {"episode": 2, "steps": 250, "reason": "theta_limit"}
    assert "achieved_rate_hz" not in out and "step_lag_ms" not in out


def test_a_summary_before_any_episode_is_all_zeros_and_realtime_adds_its_rates():
    out = summary_of(LoopStats(), run=RunInfo("realtime", 1.0, "uniform_rod", ()), steps=0)
    assert out["episodes"] == 0 and out["mean_reward"] == 0.0 and out["success_rate"] == 0.0
    assert out["wall_s"] == 0.0 and out["steps_per_s"] == 0.0 and "latency_ms" not in out
    assert out["achieved_rate_hz"] == 0.0 and out["scheduler"] in ("SCHED_FIFO", "SCHED_OTHER")
    assert out["step_lag_ms"] == {"p50": 0.0, "p99": 0.0, "max": 0.0}


def test_percentiles_are_reported_in_ms_and_json_written_whole(tmp_path):
    assert percentiles_ms([0.001, 0.003], with_mean=True) == pytest.approx(
        {"p50": 2.0, "p99": 2.98, "max": 3.0, "mean": 2.0})
    path = str(tmp_path / "progress.json")
    write_json(path, {"episodes": 3, "steps": 1500})
    with open(path) as f:
        assert json.load(f) == {"episodes": 3, "steps": 1500}
    assert not (tmp_path / "progress.json.tmp").exists()


# ---- the watchdog ------------------------------------------------------------------------------
TIMEOUTS = Timeouts(startup_s=60.0, ack_s=2.0)
LOCKSTEP_TIMEOUT_S = 1.0


class Node:
    """Does what SimNode does for each watchdog action, to the same plain parts, and records it."""

    def __init__(self, handshake: EpisodeHandshake, flow: RecorderFlow, lockstep: LockstepWait | None) -> None:
        self.handshake, self.flow, self.lockstep = handshake, flow, lockstep
        self.ready = False
        self.calls: list[tuple] = []
        self.now_s = 0.0
        self.done = False

    def graph_ready(self) -> bool:
        return self.ready

    def start_episodes(self) -> None:
        self.calls.append(("start_episodes",))
        self.handshake.begin(self.now_s)
        self.handshake.start_published(self.now_s)

    def give_up_startup(self) -> None:
        self.calls.append(("give_up_startup",))

    def repeat_start(self) -> None:
        self.calls.append(("repeat_start",))
        self.handshake.start_published(self.now_s)

    def go_on_unacked(self, timeout_s: float) -> None:
        self.calls.append(("go_on_unacked", timeout_s))
        self.handshake.end_wait()
        self.publish_frame()

    def stop_draining(self) -> None:
        self.calls.append(("stop_draining",))
        self.done = True

    def go_on_without_recorder(self) -> None:
        self.calls.append(("go_on_without_recorder",))
        self.publish_frame()

    def resend_frame(self, stamp_ns: int) -> None:
        self.calls.append(("resend_frame", stamp_ns))

    def step_without_force(self, stamp_ns: int) -> None:
        self.calls.append(("step_without_force", stamp_ns))

    def publish_frame(self) -> None:
        self.flow.count(FRAMES)
        if self.lockstep is not None:
            self.lockstep.frame_published(self.flow.published[FRAMES] * TAU_NS, self.now_s)


def watchdog(mode: str = "lockstep", recorders: int = 1, begin_s: float = 0.0):
    h = handshake(recorders=recorders)
    flow = RecorderFlow(recorders, 5, FRAMES)
    lockstep = LockstepWait(LOCKSTEP_TIMEOUT_S) if mode == "lockstep" else None
    stats = LoopStats()
    return Watchdog(TIMEOUTS, h, flow, lockstep, stats, begin_s), Node(h, flow, lockstep), stats


def check(w: Watchdog, node: Node, now_s: float, episode: int = 2) -> list[str]:
    node.now_s = now_s
    return w.check(now_s, episode, node.done, node)


def started(mode: str = "lockstep", recorders: int = 1):
    """A watchdog past start-up, with episode 1's start acknowledged and its first frame out."""
    w, node, stats = watchdog(mode, recorders)
    node.ready = True
    assert check(w, node, 1.0, episode=1) == [STARTED]
    node.handshake.end_wait()
    node.publish_frame()
    node.calls.clear()
    return w, node, stats


def test_start_up_waits_for_the_graph_then_starts_the_episodes():
    w, node, stats = watchdog(begin_s=5.0)
    assert check(w, node, 30.0, episode=1) == [] and not w.started and node.calls == []
    node.ready = True
    assert check(w, node, 31.0, episode=1) == [STARTED]
    assert w.started and stats.first_frame_s == 31.0 and node.calls == [("start_episodes",)]
    assert check(w, node, 31.1, episode=1) == []  # started once


def test_start_up_gives_up_after_its_timeout():
    w, node, _ = watchdog(begin_s=5.0)
    assert check(w, node, 65.0, episode=1) == []
    assert check(w, node, 65.01, episode=1) == [STARTUP_TIMEOUT]
    assert node.calls == [("give_up_startup",)] and not w.started


def new_start(node: Node, now_s: float) -> None:
    """The last episode ended (no frame awaits a force) and the next start went out at `now_s`."""
    if node.lockstep is not None:
        node.lockstep.give_up()
    node.handshake.begin(now_s)
    node.handshake.start_published(now_s)


def test_an_unanswered_start_is_repeated_every_half_second():
    w, node, _ = started()
    new_start(node, 10.0)
    assert check(w, node, 10.4) == []
    assert check(w, node, 10.6) == [REPEAT_START]
    assert check(w, node, 11.0) == []
    assert check(w, node, 11.2) == [REPEAT_START]
    assert node.calls == [("repeat_start",), ("repeat_start",)]


def test_an_unacknowledged_start_goes_on_after_the_ack_timeout_the_first_after_the_startup_timeout():
    w, node, stats = started()
    new_start(node, 10.0)
    assert node.handshake.ack(CONTROLLER, "hinf", 2, 2)  # the recorder never acks
    assert check(w, node, 11.9) == [REPEAT_START]
    assert check(w, node, 12.01) == [UNACKED_START]
    assert node.calls[-1] == ("go_on_unacked", 2.0) and not node.handshake.awaiting
    assert stats.counters["unacked_starts"] == 1
    assert check(w, node, 12.02) == []  # once
    new_start(node, 20.0)
    assert UNACKED_START not in check(w, node, 79.9, episode=1)  # episode 1: the start-up timeout
    assert UNACKED_START in check(w, node, 80.01, episode=1)
    assert stats.counters["unacked_starts"] == 2 and node.calls[-1] == ("go_on_unacked", 60.0)


def test_a_drain_that_does_not_finish_stops_the_run_after_the_ack_timeout():
    w, node, stats = started()
    node.lockstep.give_up()  # the last episode ended: no frame awaits a force
    assert node.flow.begin_drain(30.0)
    assert check(w, node, 32.0) == []
    assert check(w, node, 32.01) == [DRAIN_TIMEOUT]
    assert node.calls == [("stop_draining",)] and node.done
    assert check(w, node, 40.0) == []  # done: not again
    assert stats.counters == {name: 0 for name in COUNTERS}


def test_a_held_frame_goes_out_after_the_ack_timeout_as_a_recorder_stall():
    """The recorder-stall branch: the held frame is published (once), one stall is counted,
    the recorder is marked stalled so no later frame waits for it, and the frame it released
    is then waited for like any other (a lockstep timeout if its force does not come)."""
    w, node, stats = started()
    assert node.lockstep.admit(node.lockstep.awaiting_ns, 0) is None  # frame 1 answered
    for _ in range(5):
        node.flow.count(FRAMES)  # the recorder has written nothing of 7 frames
    assert node.flow.hold_next_frame(50.0)
    assert check(w, node, 51.0) == [] and node.flow.held
    assert check(w, node, 52.01) == [RECORDER_STALL]
    assert node.calls == [("go_on_without_recorder",)]
    assert stats.counters["recorder_stalls"] == 1 and node.flow.stalled and not node.flow.held
    assert node.lockstep.awaiting_ns == 7 * TAU_NS  # the released frame awaits its force
    assert check(w, node, 52.5) == []  # counted once
    assert not node.flow.hold_next_frame(52.6)  # frames go on without waiting for it
    assert check(w, node, 53.02) == [LOCKSTEP_TIMEOUT]
    assert stats.counters["recorder_stalls"] == 1 and stats.counters["lockstep_timeouts"] == 1
    assert node.flow.progress("rec", {FRAMES: 7}).recovered and not node.flow.stalled


def test_a_frame_without_its_force_is_stepped_with_0_n_after_the_lockstep_timeout():
    w, node, stats = started()
    assert node.lockstep.awaiting_ns == TAU_NS and node.lockstep.published_s == 1.0
    assert check(w, node, 1.5) == []
    assert check(w, node, 1.51) == [RESEND_FRAME]  # first it is published again, once a resend_s
    assert check(w, node, 2.0) == []
    assert check(w, node, 2.01) == [LOCKSTEP_TIMEOUT]
    assert node.calls == [("resend_frame", TAU_NS), ("step_without_force", TAU_NS)]
    assert node.lockstep.awaiting_ns is None
    assert stats.counters["lockstep_timeouts"] == 1 and stats.counters["frames_resent"] == 1
    assert check(w, node, 5.0) == []  # nothing awaited until the next frame


def test_realtime_has_no_lockstep_timeout():
    w, node, stats = started(mode="realtime", recorders=0)
    assert check(w, node, 1000.0) == [] and stats.counters["lockstep_timeouts"] == 0
