"""The loop benchmark's report: bench.md's tables and the --json summary line, from the
result dict cartpole_sim/experiments/bench.py measures (the same dict bench.json holds)."""
from __future__ import annotations

from cartpole_sim.runtime.step_profile import split_profile

NAN = float("nan")


def _throughput(res: dict) -> list[str]:
    lines = ["| sensor | controller | graph steps/s | in-process steps/s | graph / in-process | floor steps/s "
             "| slowest stage (share of floor) | graph ms/step beyond the floor | mean reward graph / in-process |",
             "|---|---|---|---|---|---|---|---|---|"]
    for key, g in res["graph"].items():
        sensor, name = key.split("/")
        p, f = res["inprocess"][key], res["floor"][key]
        lines.append(f"| {sensor} | {name} | {g['steps_per_s']:.0f} | {p['steps_per_s']:.0f} | "
                     f"{g['steps_per_s'] / p['steps_per_s']:.2f} | {f['floor_steps_per_s']:.0f} | "
                     f"{f['slowest']} ({100 * f['slowest_share']:.0f}%) | "
                     f"{1e3 / g['steps_per_s'] - f['floor_ms']:.2f} | {g['mean_reward']:.0f} / {p['mean_reward']:.0f} |")
    return lines


def _profile(res: dict) -> list[str]:
    lines = ["Where a graph step's wall time goes, ms per step (the sim's clocks; compute = the stage floor "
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
    return lines


def _transport(res: dict) -> list[str]:
    hops = res["hop_floor_ms"]
    lines = ["Transport against its floor, measured in this run: one DDS hop between two bare processes with the "
             "graph's executor, QoS and environment (cartpole_sim/experiments/hop_floor.py), median ms: "
             + ", ".join(f"{k} {v:.3f}" for k, v in hops.items())
             + ". A step's floor is three hops (the sim's output, the fixation, the force).", "",
             "| sensor | controller | transport + executors, ms/step | three-hop floor, ms | transport / floor |",
             "|---|---|---|---|---|"]
    for key, g in res["graph"].items():
        sensor, name = key.split("/")
        lines.append(f"| {sensor} | {name} | {g['transport_ms_per_step']:.2f} | {g['transport_floor_ms']:.2f} | "
                     f"{g['transport_ms_per_step'] / g['transport_floor_ms']:.2f} |")
    return lines


def _realtime(rt: dict) -> str:
    lat = rt["latency_ms"] or {}
    lag = rt["summary"]["step_lag_ms"]
    return (f"Realtime ({rt['sensor']}, hinf): {rt['steps']} steps, achieved {rt.get('achieved_hz', NAN):.2f} Hz, "
            f"missed periods {rt['missed_periods']}, late commands {rt['late_commands']}, frame-to-force latency "
            f"p50 {lat.get('p50', NAN):.2f} / p99 {lat.get('p99', NAN):.2f} / max {lat.get('max', NAN):.2f} ms "
            f"(compute on that path, render + CNN + controller: {rt['compute_ms']:.2f} ms; step lag p99 "
            f"{lag['p99']:.2f} ms, max {lag['max']:.1f} ms).")


def _memory(mem: dict) -> list[str]:
    lines = [f"Memory over a {mem['steps']}-step lockstep run ({mem['sensor']}, hinf):", "",
             "| process | peak MiB | after warm-up MiB | end MiB | growth % |", "|---|---|---|---|---|"]
    for name, m in mem["processes"].items():
        lines.append(f"| {name} | {m['peak_mib']:.0f} | {m['after_warmup_mib']:.0f} | {m['end_mib']:.0f} | {m['growth_percent']:+.2f} |")
    return lines


def markdown(res: dict) -> str:
    """bench.md: the machine, throughput per cell against the in-process loop and the floor,
    the per-stage floor, where a graph step's time goes, and (when run) realtime and memory."""
    sac = ("shipped policies" if res["sac_trained"] else
           "an untrained policy of the deployed shape (no policy ships yet; timing only)")
    lines = [f"Machine: {res['machine']}; l0 = {res['fixation']}; {res['episodes']} episodes a cell, seed {res['seed']}.",
             f"SAC: {sac}.", ""]
    lines += _throughput(res)
    lines += ["", "Per-stage floor, median ms per call: " + ", ".join(f"{k} {v:.3f}" for k, v in res["stages"].items()) + "."]
    lines += [""] + _profile(res)
    if res.get("hop_floor_ms"):
        lines += [""] + _transport(res)
    if res.get("realtime"):
        lines += ["", _realtime(res["realtime"])]
    if res.get("memory"):
        lines += [""] + _memory(res["memory"])
    return "\n".join(lines) + "\n"


def json_summary(res: dict, sensors: list[str], controllers: list[str]) -> dict:
    """The --json line: graph_steps_per_s and inprocess_steps_per_s ({sensor: {controller:
    steps/s}}), realtime_missed, latency_ms_p99 [ms], memory_growth_percent (the largest of
    any process), hop_floor_ms ({message kind: ms}) and transport_ms_per_step ({sensor:
    {controller: ms}}); None for what was not run."""
    def by(kind: str) -> dict:
        return {s: {c: res[kind][f"{s}/{c}"]["steps_per_s"] for c in controllers} for s in sensors}

    mem = res.get("memory", {}).get("processes", {})
    return {"graph_steps_per_s": by("graph"), "inprocess_steps_per_s": by("inprocess"),
            "realtime_missed": res.get("realtime", {}).get("missed_periods"),
            "latency_ms_p99": (res.get("realtime", {}).get("latency_ms") or {}).get("p99"),
            "memory_growth_percent": max((m["growth_percent"] for m in mem.values()), default=None),
            "hop_floor_ms": res.get("hop_floor_ms"),
            "transport_ms_per_step": {s: {c: res["graph"][f"{s}/{c}"].get("transport_ms_per_step") for c in controllers}
                                      for s in sensors}}
