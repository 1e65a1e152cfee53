"""Where a lockstep step's wall time goes, from the sim's own clocks and the stage floor.

``step_profile`` splits a graph run's ms per step into resets (start event to first frame,
every controller acknowledging), frame -> force (from a frame's publication to the arrival of
the force that answers it: perception and controller compute and three DDS hops with their
executor wake-ups) and the sim's side (physics, render, publishing). ``split_profile`` takes
the per-stage compute floor (cartpole_sim/experiments/stage_floor.py) off each part, leaving what the graph
adds to it. Used by the loop benchmark (cartpole_sim/experiments/bench.py); plain arithmetic, no ROS.
"""
from __future__ import annotations


def step_profile(summary: dict) -> dict[str, float]:
    """ms per step of a run_graph summary: total, resets, frame_to_force and sim_side.

    ``summary`` has steps, wall_s [s], stepping_wall_s [s] (the wall time outside resets; the
    whole wall time when absent) and latency_ms {"mean": ms} (frame_to_force is NaN without it).
    The four parts add up: total = resets + frame_to_force + sim_side.
    """
    steps = max(summary["steps"], 1)
    total = 1e3 * summary["wall_s"] / steps
    resets = 1e3 * (summary["wall_s"] - summary.get("stepping_wall_s", summary["wall_s"])) / steps
    loop = (summary.get("latency_ms") or {}).get("mean", float("nan"))
    return {"total": total, "resets": resets, "frame_to_force": loop, "sim_side": total - resets - loop}


def split_profile(profile: dict[str, float], stages: dict[str, float], sensor: str, controller: str) -> dict:
    """A step_profile [ms/step] split into compute (the stage floor [ms] of the sensor's and the
    controller's stages) and what the graph adds: resets, transport_and_executors (frame ->
    force beyond perception and controller compute), sim_publish_and_executor (the sim's side
    beyond physics and render); with largest_overhead (the name of the largest addition) and
    largest_overhead_share (its share of the total)."""
    perception = 0.0 if sensor == "true" else stages[f"cnn_{sensor}"]
    sim_compute = stages["physics_step"] + (0.0 if sensor == "true" else stages["render"])
    loop_compute = perception + stages[f"controller_{controller}"]
    parts = {"resets": profile["resets"],
             "transport_and_executors": profile["frame_to_force"] - loop_compute,
             "sim_publish_and_executor": profile["sim_side"] - sim_compute,
             "compute": loop_compute + sim_compute}
    top = max((k for k in parts if k != "compute"), key=parts.get)
    return {**parts, "largest_overhead": top, "largest_overhead_share": parts[top] / profile["total"]}
