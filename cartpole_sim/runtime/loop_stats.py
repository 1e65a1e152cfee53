"""The sim loop's counters, timings and episode results, and the run summary, without ROS.

Times are wall-clock seconds of a monotonic clock; latencies and lags are kept in s and
reported in ms. The summary's fields are those of the sim's JSON (README, "Sim node
parameters" and "Faults and hostile input").
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Iterable, Mapping

import numpy as np

from cartpole_sim.plant.episode import MAX_STEPS

# The loop's counters, in the order the summary lists them.
COUNTERS = ("stale_forces", "future_forces", "repeated_forces", "lockstep_timeouts", "frames_resent",
            "late_commands", "missed_periods", "unacked_starts", "frames_held_for_recorder", "recorder_stalls")


@dataclass(frozen=True)
class RunInfo:
    """What the summary says about the run's set-up."""

    mode: str  # lockstep | realtime
    fixation_m: float  # l0 [m]
    pole_model: str
    images: tuple[str, ...]  # rendered image kinds


class LoopStats:
    """Counters, frame-to-force latencies, realtime step lags, episode results and wall times."""

    def __init__(self) -> None:
        self.counters = {name: 0 for name in COUNTERS}
        self.results: list[dict] = []  # {"episode", "steps", "reason"} per finished episode
        self.latencies_s: list[float] = []  # wall time from a frame's publication to its force
        self.lags_s: list[float] = []  # realtime: how late each step was taken
        self.first_frame_s: float | None = None  # when episodes began (wall_s counts from it)
        self.frame_s = 0.0  # when the current frame was published
        self.episode_s = 0.0  # when the current episode's first frame was published
        self.stepping_wall_s = 0.0  # wall time spent in episodes (not waiting for resets)

    def count(self, name: str) -> None:
        """One more of counter `name` (one of COUNTERS)."""
        self.counters[name] += 1

    def frame_published(self, now_s: float) -> None:
        self.frame_s = now_s

    def force_accepted(self, now_s: float) -> None:
        """The current frame's force arrived at `now_s`: one latency sample."""
        self.latencies_s.append(now_s - self.frame_s)

    def episode_began(self, now_s: float) -> None:
        """The episode's first frame goes out at `now_s`."""
        self.episode_s = now_s

    def episode_ended(self, now_s: float, episode: int, steps: int, reason: str) -> None:
        """Episode `episode` ended at `now_s` after `steps` steps (its reward) for `reason`."""
        self.stepping_wall_s += now_s - self.episode_s
        self.results.append({"episode": episode, "steps": steps, "reason": reason})

    def realtime_step(self, lag_s: float, period_s: float, answered: bool) -> None:
        """A realtime step taken `lag_s` after its deadline: a missed period if over a period
        late, a late command if its frame got no answer within the period."""
        self.lags_s.append(lag_s)
        if lag_s > period_s:
            self.count("missed_periods")
        if not answered:
            self.count("late_commands")

    def summary(self, now_s: float, run: RunInfo, total_steps: int, forces_clamped: int,
                forces_rejected: int, handshakes_rejected: Mapping[str, int],
                published: Mapping[str, int], recorder_missing: Mapping[str, int]) -> dict:
        """The run's JSON summary at `now_s`."""
        wall = (now_s - self.first_frame_s) if self.first_frame_s else 0.0
        steps = [r["steps"] for r in self.results]
        out = {
            "mode": run.mode, "fixation": run.fixation_m, "pole_model": run.pole_model,
            "images": sorted(run.images), "episodes": len(steps),
            "mean_reward": float(np.mean(steps)) if steps else 0.0,
            "success_rate": float(np.mean([r["reason"] == MAX_STEPS for r in self.results])) if steps else 0.0,
            "steps": total_steps, "wall_s": wall,
            "steps_per_s": total_steps / wall if wall > 0 else 0.0,
            "forces_clamped": forces_clamped, "forces_rejected": forces_rejected,
            **self.counters, "handshakes_rejected": dict(handshakes_rejected),
            "published": published, "results": self.results,
            # messages the sim published that its recorders' last progress did not hold
            "recorder_missing": dict(recorder_missing),
        }
        if self.latencies_s:
            out["latency_ms"] = percentiles_ms(self.latencies_s, with_mean=True)
        # wall time inside episodes; the rest of wall_s is spent in reset handshakes
        out["stepping_wall_s"] = self.stepping_wall_s
        # the first frame on this host's monotonic clock (CLOCK_MONOTONIC: the same in every
        # process), from which the launcher computes its start-up time
        out["first_frame_monotonic_s"] = self.first_frame_s
        if run.mode == "realtime":
            out["achieved_rate_hz"] = total_steps / self.stepping_wall_s if self.stepping_wall_s else 0.0
            out["scheduler"] = scheduler_name()
            out["step_lag_ms"] = percentiles_ms(self.lags_s or [0.0], with_mean=False)
        return out


def percentiles_ms(samples_s: Iterable[float], with_mean: bool) -> dict[str, float]:
    """p50, p99 and max (and mean, if asked) of samples in s, in ms."""
    ms = np.array(list(samples_s)) * 1e3
    out = {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}
    if with_mean:
        out["mean"] = float(ms.mean())
    return out


def scheduler_name() -> str:
    """This process's scheduling policy as the summary names it."""
    return "SCHED_FIFO" if os.sched_getscheduler(0) == os.SCHED_FIFO else "SCHED_OTHER"


def write_json(path: str, value: dict, indent: int | None = None) -> None:
    """Write `value` to `path` as JSON, atomically (readers never see a partial file)."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(value, f, indent=indent)
    os.replace(tmp, path)
