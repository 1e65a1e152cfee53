"""Loop performance: throughput, latency and memory of the graph, against the in-process loop.

One run on one machine (issue 8), for a ``BenchSpec``:
  (a) lockstep steps/s through the ROS graph (sim -> perception -> controller -> sim) for each
      sensor x controller cell (``graph_cell``), profiled from the sim's clocks
      (cartpole_sim/runtime/step_profile.py);
  (b) the same loop in-process through the Gymnasium env (``inprocess_cell``), the reference;
  (c) the per-stage compute floor (cartpole_sim/experiments/stage_floor.py);
  (d) realtime mode (``realtime_run``): achieved rate, missed periods, late commands,
      frame-to-force latency;
  (e) peak resident memory of every process and its growth (``memory_run``,
      cartpole_sim/runtime/proc_memory.py);
  (f) the transport floor: one DDS hop of each message kind a step carries, between two bare
      processes with the graph's executor, QoS and environment (hop_floor.py), so each cell's
      transport per step (frame -> force beyond compute) stands beside the three-hop floor
      measured in the same run.
(d) and (e) size their episode counts from (a)'s mean episode length, 1.3x over.
``run`` measures, writes OUT/bench.json and OUT/bench.md (cartpole_sim/experiments/bench_report.py) and
optionally prints the JSON summary line; scripts/bench.py is its command line.

Controllers: H-infinity is the cell's shipped default (cartpole_control/synthesis/hinf.py, "best"); SAC
is the shipped policy where one exists, else an untrained policy of the deployed shape (its
cost per step does not depend on its weights).
"""
from __future__ import annotations

import json
import math
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cartpole_sim.experiments.bench_report import json_summary, markdown
from cartpole_sim.cells import CONTROLLERS, SENSORS
from cartpole_sim.runtime.graph import GraphSpec, run_graph
from cartpole_sim.runtime.proc_memory import MemorySampler
from cartpole_sim.experiments.hop_floor import cell_floor
from cartpole_sim.experiments.hop_floor import measure as measure_hops
from cartpole_sim.experiments.stage_floor import floor_by_sensor, stage_floor
from cartpole_sim.runtime.step_profile import split_profile, step_profile

EPISODE_MARGIN = 1.3  # (d) and (e) run this many times the steps asked, by (a)'s mean episode
FALLBACK_EPISODE_STEPS = 100.0  # the episode length assumed when (a) did not run the cell


@dataclass
class BenchSpec:
    """What one benchmark run measures (the flags of scripts/bench.py)."""

    fixation_m: float = 1.0
    sensors: list[str] = field(default_factory=lambda: list(SENSORS))
    controllers: list[str] = field(default_factory=lambda: list(CONTROLLERS))
    episodes: int = 20  # per cell, graph and in-process
    stage_calls: int = 500  # calls per stage timing
    hop_trips: int = 2000  # round trips per message kind of the transport floor
    realtime_steps: int = 10_000  # 0 skips (d)
    realtime_sensor: str = "depth"
    memory_steps: int = 100_000  # 0 skips (e)
    memory_sensor: str = "depth"
    seed: int = 0
    domain_id: int | None = None  # None: a free one for each graph (domains.py)

    def __post_init__(self) -> None:
        if (self.episodes < 1 or self.stage_calls < 10 or self.hop_trips < 10 or self.realtime_steps < 0
                or self.memory_steps < 0):
            raise ValueError("--episodes >= 1, --stage-calls >= 10, --hop-trips >= 10, --realtime-steps and "
                             "--memory-steps >= 0")


def sac_policy(sensor: str, fixation_m: float, tmpdir: str) -> tuple[str, bool]:
    """(path, shipped): the shipped policy of the cell, or an untrained one of the deployed
    shape saved once in tmpdir (timing only: its cost per step does not depend on weights)."""
    from cartpole_control.sac.policy import DEFAULT_FORCES, policy_path

    shipped = policy_path(sensor, fixation_m)
    if os.path.exists(shipped):
        return shipped, True
    path = os.path.join(tmpdir, "untrained_sac.zip")
    if not os.path.exists(path):
        from cartpole_control.sac.networks import make_sac
        from cartpole_control.sac.z_history_env import WithState, ZHistoryEnv

        env = ZHistoryEnv("true", fixation_m, forces=DEFAULT_FORCES)  # the observation the SAC node requires
        make_sac(WithState(env), "true", [1.0] * 4, seed=0, buffer_size=1, learning_starts=0).save(path)
        env.close()
    return path, False


def make_controller(name: str, sensor: str, fixation_m: float, sac_path: str) -> Any:
    """The shipped H-infinity controller, or the SAC policy at sac_path (shipped or untrained):
    either answers act(z [m]) with a force [N]."""
    from cartpole_control.studies.shipped_controllers import shipped_controller
    from cartpole_control.sac.policy import SacController

    return shipped_controller("hinf", sensor, fixation_m) if name == "hinf" else SacController.load(sac_path)


def graph_cell(name: str, sensor: str, fixation_m: float, episodes: int, seed: int, domain_id: int | None,
               sac_path: str) -> dict:
    """(a) one cell through the ROS graph, lockstep: steps, steps_per_s, mean_reward,
    latency_ms, lockstep_timeouts and profile_ms (step_profile)."""
    params = {"policy_path": sac_path} if name == "sac" else {}
    r = run_graph(GraphSpec(controller=name, sensor=sensor, fixation=fixation_m, episodes=episodes, seed=seed,
                            domain_id=domain_id, controller_params=params), timeout_s=900)
    return {"steps": r["steps"], "steps_per_s": r["steps_per_s"], "mean_reward": r["mean_reward"],
            "latency_ms": r.get("latency_ms"), "lockstep_timeouts": r["lockstep_timeouts"],
            "profile_ms": step_profile(r)}


def inprocess_cell(name: str, sensor: str, fixation_m: float, episodes: int, seed: int, sac_path: str) -> dict:
    """(b) the same loop through the Gymnasium env (ZHistoryEnv: the project's sim and the same
    FixationEstimator), the controller answering the newest z of each observation."""
    from cartpole_control.sac.z_history_env import env_episodes
    from cartpole_control.sac.z_history_env import ZHistoryEnv

    env = ZHistoryEnv(sensor, fixation_m)
    try:
        ctrl = make_controller(name, sensor, fixation_m, sac_path)
        t0 = time.perf_counter()
        rewards = env_episodes(env, ctrl, episodes, seed)
        wall = time.perf_counter() - t0
    finally:
        env.close()
    # every step of an episode is one env step, the failing one included
    steps = int(np.sum(rewards)) + sum(r < 500 for r in rewards)
    return {"steps": steps, "steps_per_s": steps / wall, "mean_reward": float(np.mean(rewards))}


def episodes_for(steps: int, graph: dict, key: str, episodes_run: int) -> int:
    """Episodes that give at least about `steps` steps, EPISODE_MARGIN over, from the mean
    episode length of (a)'s cell `key` (FALLBACK_EPISODE_STEPS when it did not run)."""
    per_episode = (graph[key]["steps"] / episodes_run) if key in graph else FALLBACK_EPISODE_STEPS
    return max(1, math.ceil(EPISODE_MARGIN * steps / max(per_episode, 1.0)))


def realtime_run(spec: BenchSpec, graph: dict, stages: dict) -> dict:
    """(d) H-infinity on spec.realtime_sensor in realtime mode, seed spec.seed + 1."""
    sensor = spec.realtime_sensor
    episodes = episodes_for(spec.realtime_steps, graph, f"{sensor}/hinf", spec.episodes)
    print(f"bench: realtime, {episodes} episodes ...", file=sys.stderr)
    r = run_graph(GraphSpec(controller="hinf", sensor=sensor, fixation=spec.fixation_m, episodes=episodes,
                            mode="realtime", seed=spec.seed + 1, domain_id=spec.domain_id), timeout_s=3600)
    compute = stages["controller_hinf"] + (0.0 if sensor == "true" else stages["render"] + stages[f"cnn_{sensor}"])
    return {"sensor": sensor, "steps": r["steps"], "compute_ms": compute, "achieved_hz": r.get("achieved_rate_hz"),
            "missed_periods": r["missed_periods"], "late_commands": r["late_commands"],
            "latency_ms": r.get("latency_ms"), "summary": r}


def memory_run(spec: BenchSpec, graph: dict) -> dict:
    """(e) H-infinity on spec.memory_sensor, lockstep, seed spec.seed + 2, memory sampled."""
    sensor = spec.memory_sensor
    episodes = episodes_for(spec.memory_steps, graph, f"{sensor}/hinf", spec.episodes)
    print(f"bench: memory, {episodes} episodes ...", file=sys.stderr)
    sampler = MemorySampler()
    r = run_graph(GraphSpec(controller="hinf", sensor=sensor, fixation=spec.fixation_m, episodes=episodes,
                            seed=spec.seed + 2, domain_id=spec.domain_id), timeout_s=7200, monitor=sampler)
    return {"sensor": sensor, "steps": r["steps"], "processes": sampler.report()}


def measure(spec: BenchSpec) -> dict:
    """(a) to (e) of the module docstring; the dict bench.json holds."""
    import torch

    torch.set_num_threads(1)  # as the perception and SAC nodes
    l0 = spec.fixation_m
    res = {"machine": f"{platform.machine()}, {os.cpu_count()} cpus, Python {platform.python_version()}, "
                      f"torch {torch.__version__}", "fixation": l0, "episodes": spec.episodes, "seed": spec.seed,
           "graph": {}, "inprocess": {}}
    with tempfile.TemporaryDirectory(prefix="bench_") as tmp:
        sac_path, res["sac_trained"] = sac_policy("true", l0, tmp)
        for sensor in spec.sensors:
            for name in spec.controllers:
                path = sac_policy(sensor, l0, tmp)[0] if name == "sac" else ""
                key = f"{sensor}/{name}"
                print(f"bench: {key} graph ...", file=sys.stderr)
                res["graph"][key] = graph_cell(name, sensor, l0, spec.episodes, spec.seed, spec.domain_id, path)
                print(f"bench: {key} in-process ...", file=sys.stderr)
                res["inprocess"][key] = inprocess_cell(name, sensor, l0, spec.episodes, spec.seed, path)
                print(f"bench: {key}: graph {res['graph'][key]['steps_per_s']:.0f} steps/s, in-process "
                      f"{res['inprocess'][key]['steps_per_s']:.0f}", file=sys.stderr)
        print("bench: stage floor ...", file=sys.stderr)
        res["stages"] = stage_floor(l0, sac_path, spec.stage_calls)
        res["floor"] = {k: v for k, v in floor_by_sensor(res["stages"]).items() if k in res["graph"]}
        print("bench: transport floor ...", file=sys.stderr)
        res["hop_floor_ms"] = measure_hops(trips=spec.hop_trips)
        for key, g in res["graph"].items():
            sensor, name = key.split("/")
            g["transport_ms_per_step"] = split_profile(g["profile_ms"], res["stages"], sensor, name)["transport_and_executors"]
            g["transport_floor_ms"] = cell_floor(res["hop_floor_ms"], sensor)
        if spec.realtime_steps:
            res["realtime"] = realtime_run(spec, res["graph"], res["stages"])
        if spec.memory_steps:
            res["memory"] = memory_run(spec, res["graph"])
    return res


def run(spec: BenchSpec, out_dir: str, json_line: bool = False) -> int:
    """Measure, write out_dir/bench.json and out_dir/bench.md, print bench.md to stderr and,
    with json_line, the json_summary as the last stdout line. Returns 0."""
    res = measure(spec)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "bench.json"), "w") as f:
        json.dump(res, f, indent=1)
    md = markdown(res)
    with open(os.path.join(out_dir, "bench.md"), "w") as f:
        f.write(md)
    print(md, file=sys.stderr)
    if json_line:
        print(json.dumps(json_summary(res, spec.sensors, spec.controllers)))
    return 0
