#!/usr/bin/env python3
"""Loop performance: throughput, latency and memory of the graph, against the in-process loop.

Measures, in one run on one machine (issue 8):
  (a) lockstep steps/s through the ROS graph (sim -> perception -> controller -> sim) for each
      --sensors x --controllers cell, --episodes episodes from seed --seed;
  (b) the same loop in-process through the Gymnasium env (cartpole_control/z_history_env.py:
      the same sim, perception model and controller, no ROS), the reference; one torch
      thread, as in the nodes;
  (c) the per-stage compute floor, median ms per call: physics step, render, CNN inference
      (depth, RGB), controller (H-infinity, SAC), and each sensor's sum with its largest share;
  (d) realtime mode for at least --realtime-steps steps (--realtime-sensor, H-infinity):
      achieved rate, missed periods, late commands, frame-to-force latency p50 / p99 / max (the
      sim measures from the frame's stamp to the arrival of the force that answers it);
  (e) peak resident memory of every process, and its growth from the end of warm-up (10% of
      the wall time) to the end (95% of it) over a --memory-steps lockstep run.
Each graph cell of (a) is also profiled from the sim's clocks: ms per step in resets, in the
frame -> force path (perception, controller, three DDS hops) and on the sim's side, each split
into compute (the floor of (c)) and what the graph adds; the report names the largest addition.
(d) and (e) size their episode counts from (a)'s mean episode length, 1.3x over, so they run
at least about the steps asked; the report gives the steps run.

Controllers: H-infinity is the cell's shipped default (cartpole_control/hinf.py, "best"); SAC
is the shipped policy where one exists, else an untrained policy of the deployed shape (its
cost per step does not depend on its weights; the report says which). Writes OUT/bench.json
and OUT/bench.md; with --json the last stdout line is a JSON object with graph_steps_per_s and
inprocess_steps_per_s (each {sensor: {controller: value}}), realtime_missed, latency_ms_p99
and memory_growth_percent.

Example:
  python scripts/bench.py --json
  python scripts/bench.py --sensors true depth --controllers hinf --episodes 10 --realtime-steps 2000 --memory-steps 20000
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
import torch  # noqa: E402

from cartpole_control.rollout import env_episodes, shipped_controller  # noqa: E402
from cartpole_control.sac import DEFAULT_FORCES, SacController, policy_path  # noqa: E402
from cartpole_perception.estimator import FixationEstimator  # noqa: E402
from cartpole_sim.graph import GraphSpec, run_graph  # noqa: E402
from cartpole_sim.simulation import Simulation  # noqa: E402

SENSORS, CONTROLLERS = ("true", "depth", "rgb"), ("hinf", "sac")


def sac_policy(sensor: str, l0: float, tmpdir: str) -> tuple[str, bool]:
    """The shipped policy for the cell, or an untrained one of the deployed shape (timing only)."""
    shipped = policy_path(sensor, l0)
    if os.path.exists(shipped):
        return shipped, True
    path = os.path.join(tmpdir, "untrained_sac.zip")
    if not os.path.exists(path):
        from cartpole_control.sac_networks import make_sac
        from cartpole_control.z_history_env import WithState, ZHistoryEnv

        env = ZHistoryEnv("true", l0, forces=DEFAULT_FORCES)  # the observation the SAC node requires
        make_sac(WithState(env), "true", [1.0] * 4, seed=0, buffer_size=1, learning_starts=0).save(path)
        env.close()
    return path, False


def make_controller(name: str, sensor: str, l0: float, sac_path: str):
    """The shipped H-infinity controller, or the SAC policy at sac_path (shipped or untrained)."""
    return shipped_controller("hinf", sensor, l0) if name == "hinf" else SacController.load(sac_path)


def graph_params(name: str, sac_path: str) -> dict:
    return {"policy_path": sac_path} if name == "sac" else {}


def graph_cell(name, sensor, l0, episodes, seed, domain, sac_path) -> dict:
    r = run_graph(GraphSpec(controller=name, sensor=sensor, fixation=l0, episodes=episodes, seed=seed,
                            domain_id=domain, controller_params=graph_params(name, sac_path)), timeout_s=900)
    return {"steps": r["steps"], "steps_per_s": r["steps_per_s"], "mean_reward": r["mean_reward"],
            "latency_ms": r.get("latency_ms"), "lockstep_timeouts": r["lockstep_timeouts"],
            "profile_ms": step_profile(r)}


def step_profile(summary: dict) -> dict:
    """Where one lockstep step's wall time goes [ms/step], from the sim's own clocks: resets
    (start event to first frame, every controller acknowledging), frame -> force (from the
    frame's publication to its force's arrival: perception and controller compute and three
    transports with their executor wake-ups), and the sim's side (physics, render, publishing)."""
    steps = max(summary["steps"], 1)
    total = 1e3 * summary["wall_s"] / steps
    resets = 1e3 * (summary["wall_s"] - summary.get("stepping_wall_s", summary["wall_s"])) / steps
    loop = (summary.get("latency_ms") or {}).get("mean", float("nan"))
    return {"total": total, "resets": resets, "frame_to_force": loop, "sim_side": total - resets - loop}


def split_profile(profile: dict, stages: dict, sensor: str, controller: str) -> dict:
    """profile_ms split into compute (the stage floor) and what the graph adds to it."""
    perception = 0.0 if sensor == "true" else stages[f"cnn_{sensor}"]
    sim_compute = stages["physics_step"] + (0.0 if sensor == "true" else stages["render"])
    loop_compute = perception + stages[f"controller_{controller}"]
    parts = {"resets": profile["resets"],
             "transport_and_executors": profile["frame_to_force"] - loop_compute,
             "sim_publish_and_executor": profile["sim_side"] - sim_compute,
             "compute": loop_compute + sim_compute}
    top = max((k for k in parts if k != "compute"), key=parts.get)
    return {**parts, "largest_overhead": top, "largest_overhead_share": parts[top] / profile["total"]}


def inprocess_cell(name, sensor, l0, episodes, seed, sac_path) -> dict:
    """The same loop through the Gymnasium env (ZHistoryEnv: the project's sim and the same
    FixationEstimator), the controller answering the newest z of each observation."""
    from cartpole_control.z_history_env import ZHistoryEnv

    env = ZHistoryEnv(sensor, l0)
    try:
        ctrl = make_controller(name, sensor, l0, sac_path)
        t0 = time.perf_counter()
        rewards = env_episodes(env, ctrl, episodes, seed)
        wall = time.perf_counter() - t0
    finally:
        env.close()
    # every step of an episode is one env step, the failing one included
    steps = int(np.sum(rewards)) + sum(r < 500 for r in rewards)
    return {"steps": steps, "steps_per_s": steps / wall, "mean_reward": float(np.mean(rewards))}


def median_ms(fn, n: int, warmup: int = 20) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def stage_floor(l0: float, sac_path: str, n: int) -> dict:
    """Median ms per call of each stage of one step."""
    sim = Simulation(fixation_m=l0, seed=0)
    sim.start_episode()

    def physics():
        if sim.step(0.0) is not None:
            sim.start_episode()

    out = {"physics_step": median_ms(physics, n)}
    sim.start_episode()
    rgb, depth = sim.camera.render(sim.world.client)
    out["render"] = median_ms(lambda: sim.camera.render(sim.world.client), n)
    sim.close()
    for modality, image in (("depth", depth), ("rgb", rgb)):
        est = FixationEstimator(modality, l0)
        out[f"cnn_{modality}"] = median_ms(lambda: est.from_image(image), n)
    hinf = shipped_controller("hinf", "true", l0)
    out["controller_hinf"] = median_ms(lambda: hinf.act(0.01), n)
    sac = SacController.load(sac_path)
    out["controller_sac"] = median_ms(lambda: sac.act(0.01), n)
    return out


def floor_by_sensor(stages: dict) -> dict:
    """Per sensor and controller: the summed floor [ms] and its largest stage with its share."""
    out = {}
    for sensor in SENSORS:
        for name in CONTROLLERS:
            parts = {"physics_step": stages["physics_step"], f"controller_{name}": stages[f"controller_{name}"]}
            if sensor != "true":
                parts["render"] = stages["render"]
                parts[f"cnn_{sensor}"] = stages[f"cnn_{sensor}"]
            total = sum(parts.values())
            top = max(parts, key=parts.get)
            out[f"{sensor}/{name}"] = {"floor_ms": total, "floor_steps_per_s": 1e3 / total,
                                      "slowest": top, "slowest_share": parts[top] / total}
    return out


class MemorySampler:
    """VmRSS / VmHWM of the graph's processes from /proc, at most once a second."""

    def __init__(self) -> None:
        self.t0, self.last, self.samples = time.monotonic(), 0.0, []  # (t, {name: rss_kib})
        self.peak_kib: dict[str, int] = {}

    @staticmethod
    def status(pid: int) -> dict:
        out = {}
        try:
            with open(f"/proc/{pid}/status") as f:
                for line in f:
                    if line.startswith(("VmRSS:", "VmHWM:")):
                        k, v = line.split(":")
                        out[k] = int(v.split()[0])
        except OSError:
            pass
        return out

    def __call__(self, pids: dict) -> None:
        now = time.monotonic()
        if now - self.last < 1.0:
            return
        self.last = now
        rss = {}
        for name, pid in pids.items():
            st = self.status(pid)
            if "VmRSS" in st:
                rss[name] = st["VmRSS"]
                self.peak_kib[name] = max(self.peak_kib.get(name, 0), st.get("VmHWM", 0))
        self.samples.append((now - self.t0, rss))

    def report(self, warmup_fraction: float = 0.1) -> dict:
        if len(self.samples) < 3:
            return {}
        t_end = self.samples[-1][0]
        warm = next(s for t, s in self.samples if t >= warmup_fraction * t_end)
        # the last sample before the final 5% of the run: the very last may catch a node exiting
        end = [s for t, s in self.samples if t <= 0.95 * t_end][-1]
        return {name: {"peak_mib": self.peak_kib.get(name, 0) / 1024, "after_warmup_mib": warm[name] / 1024,
                       "end_mib": end[name] / 1024,
                       "growth_percent": 100.0 * (end[name] - warm[name]) / warm[name]}
                for name in end if name in warm and warm[name] > 0}


def markdown(res: dict) -> str:
    lines = [f"Machine: {res['machine']}; l0 = {res['fixation']}; {res['episodes']} episodes a cell, seed {res['seed']}.",
             f"SAC: {'shipped policies' if res['sac_trained'] else 'an untrained policy of the deployed shape (no policy ships yet; timing only)'}.",
             "", "| sensor | controller | graph steps/s | in-process steps/s | graph / in-process | floor steps/s "
             "| slowest stage (share of floor) | graph ms/step beyond the floor | mean reward graph / in-process |",
             "|---|---|---|---|---|---|---|---|---|"]
    for key, g in res["graph"].items():
        sensor, name = key.split("/")
        p, f = res["inprocess"][key], res["floor"][key]
        lines.append(f"| {sensor} | {name} | {g['steps_per_s']:.0f} | {p['steps_per_s']:.0f} | "
                     f"{g['steps_per_s'] / p['steps_per_s']:.2f} | {f['floor_steps_per_s']:.0f} | "
                     f"{f['slowest']} ({100 * f['slowest_share']:.0f}%) | "
                     f"{1e3 / g['steps_per_s'] - f['floor_ms']:.2f} | {g['mean_reward']:.0f} / {p['mean_reward']:.0f} |")
    lines += ["", "Per-stage floor, median ms per call: " + ", ".join(f"{k} {v:.3f}" for k, v in res["stages"].items()) + "."]
    lines += ["", "Where a graph step's wall time goes, ms per step (the sim's clocks; compute = the stage floor "
              "of physics, render, CNN and controller; transport = the frame -> force time beyond perception and "
              "controller compute: three DDS hops and their executor wake-ups; sim publish = the sim's time beyond "
              "physics and render):", "",
              "| sensor | controller | total | compute | transport + executors | sim publish + executor | resets | largest overhead (share of total) |",
              "|---|---|---|---|---|---|---|---|"]
    for key, g in res["graph"].items():
        sensor, name = key.split("/")
        sp = split_profile(g["profile_ms"], res["stages"], sensor, name)
        lines.append(f"| {sensor} | {name} | {g['profile_ms']['total']:.2f} | {sp['compute']:.2f} | "
                     f"{sp['transport_and_executors']:.2f} | {sp['sim_publish_and_executor']:.2f} | {sp['resets']:.2f} | "
                     f"{sp['largest_overhead']} ({100 * sp['largest_overhead_share']:.0f}%) |")
    rt = res.get("realtime")
    if rt:
        lat = rt["latency_ms"] or {}
        lines += ["", f"Realtime ({rt['sensor']}, hinf): {rt['steps']} steps, achieved {rt.get('achieved_hz', float('nan')):.2f} Hz, "
                      f"missed periods {rt['missed_periods']}, late commands {rt['late_commands']}, frame-to-force latency "
                      f"p50 {lat.get('p50', float('nan')):.2f} / p99 {lat.get('p99', float('nan')):.2f} / max {lat.get('max', float('nan')):.2f} ms "
                      f"(compute on that path, render + CNN + controller: {rt['compute_ms']:.2f} ms; step lag p99 "
                      f"{rt['summary']['step_lag_ms']['p99']:.2f} ms, max {rt['summary']['step_lag_ms']['max']:.1f} ms)."]
    mem = res.get("memory")
    if mem:
        lines += ["", f"Memory over a {mem['steps']}-step lockstep run ({mem['sensor']}, hinf):", "",
                  "| process | peak MiB | after warm-up MiB | end MiB | growth % |", "|---|---|---|---|---|"]
        for name, m in mem["processes"].items():
            lines.append(f"| {name} | {m['peak_mib']:.0f} | {m['after_warmup_mib']:.0f} | {m['end_mib']:.0f} | {m['growth_percent']:+.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixation", type=float, default=1.0)
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(SENSORS))
    ap.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    ap.add_argument("--episodes", type=int, default=20, help="episodes per cell, graph and in-process")
    ap.add_argument("--stage-calls", type=int, default=500, help="calls per stage timing")
    ap.add_argument("--realtime-steps", type=int, default=10_000, help="0 skips (d)")
    ap.add_argument("--realtime-sensor", choices=SENSORS, default="depth")
    ap.add_argument("--memory-steps", type=int, default=100_000, help="0 skips (e)")
    ap.add_argument("--memory-sensor", choices=SENSORS, default="depth")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--domain-id", type=int, default=61)
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "bench"))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.stage_calls < 10 or a.realtime_steps < 0 or a.memory_steps < 0:
        ap.error("--episodes >= 1, --stage-calls >= 10, --realtime-steps and --memory-steps >= 0")
    torch.set_num_threads(1)  # as the perception and SAC nodes
    l0 = a.fixation
    res = {"machine": f"{platform.machine()}, {os.cpu_count()} cpus, Python {platform.python_version()}, "
                      f"torch {torch.__version__}", "fixation": l0, "episodes": a.episodes, "seed": a.seed,
           "graph": {}, "inprocess": {}}
    with tempfile.TemporaryDirectory(prefix="bench_") as tmp:
        sac_path, res["sac_trained"] = sac_policy("true", l0, tmp)
        for sensor in a.sensors:
            for name in a.controllers:
                path = sac_policy(sensor, l0, tmp)[0] if name == "sac" else ""
                key = f"{sensor}/{name}"
                print(f"bench: {key} graph ...", file=sys.stderr)
                res["graph"][key] = graph_cell(name, sensor, l0, a.episodes, a.seed, a.domain_id, path)
                print(f"bench: {key} in-process ...", file=sys.stderr)
                res["inprocess"][key] = inprocess_cell(name, sensor, l0, a.episodes, a.seed, path)
                print(f"bench: {key}: graph {res['graph'][key]['steps_per_s']:.0f} steps/s, in-process "
                      f"{res['inprocess'][key]['steps_per_s']:.0f}", file=sys.stderr)
        print("bench: stage floor ...", file=sys.stderr)
        res["stages"] = stage_floor(l0, sac_path, a.stage_calls)
        res["floor"] = {k: v for k, v in floor_by_sensor(res["stages"]).items() if k in res["graph"]}
        if a.realtime_steps:
            key = f"{a.realtime_sensor}/hinf"
            per_episode = (res["graph"][key]["steps"] / a.episodes) if key in res["graph"] else 100.0
            episodes = max(1, math.ceil(1.3 * a.realtime_steps / max(per_episode, 1.0)))
            print(f"bench: realtime, {episodes} episodes ...", file=sys.stderr)
            r = run_graph(GraphSpec(controller="hinf", sensor=a.realtime_sensor, fixation=l0, episodes=episodes,
                                    mode="realtime", seed=a.seed + 1, domain_id=a.domain_id), timeout_s=3600)
            st = res["stages"]
            compute = st["controller_hinf"] + (0.0 if a.realtime_sensor == "true" else
                                               st["render"] + st[f"cnn_{a.realtime_sensor}"])
            res["realtime"] = {"sensor": a.realtime_sensor, "steps": r["steps"], "compute_ms": compute, "achieved_hz": r.get("achieved_rate_hz"),
                               "missed_periods": r["missed_periods"], "late_commands": r["late_commands"],
                               "latency_ms": r.get("latency_ms"), "summary": r}
        if a.memory_steps:
            key = f"{a.memory_sensor}/hinf"
            per_episode = (res["graph"][key]["steps"] / a.episodes) if key in res["graph"] else 100.0
            episodes = max(1, math.ceil(1.3 * a.memory_steps / max(per_episode, 1.0)))
            print(f"bench: memory, {episodes} episodes ...", file=sys.stderr)
            sampler = MemorySampler()
            r = run_graph(GraphSpec(controller="hinf", sensor=a.memory_sensor, fixation=l0, episodes=episodes,
                                    seed=a.seed + 2, domain_id=a.domain_id), timeout_s=7200, monitor=sampler)
            res["memory"] = {"sensor": a.memory_sensor, "steps": r["steps"], "processes": sampler.report()}
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "bench.json"), "w") as f:
        json.dump(res, f, indent=1)
    md = markdown(res)
    with open(os.path.join(a.out, "bench.md"), "w") as f:
        f.write(md)
    print(md, file=sys.stderr)
    if a.json:
        by = lambda kind: {s: {c: res[kind][f"{s}/{c}"]["steps_per_s"] for c in a.controllers}  # noqa: E731
                           for s in a.sensors}
        mem = res.get("memory", {}).get("processes", {})
        print(json.dumps({"graph_steps_per_s": by("graph"), "inprocess_steps_per_s": by("inprocess"),
                          "realtime_missed": res.get("realtime", {}).get("missed_periods"),
                          "latency_ms_p99": (res.get("realtime", {}).get("latency_ms") or {}).get("p99"),
                          "memory_growth_percent": max((m["growth_percent"] for m in mem.values()), default=None)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
