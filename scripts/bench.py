#!/usr/bin/env python3
"""Loop performance: throughput, latency and memory of the graph, against the in-process loop.

Measures, in one run on one machine (issue 8; cartpole_sim/experiments/bench.py):
  (a) lockstep steps/s through the ROS graph (sim -> perception -> controller -> sim) for each
      --sensors x --controllers cell, --episodes episodes from seed --seed;
  (b) the same loop in-process through the Gymnasium env (cartpole_control/sac/z_history_env.py:
      the same sim, perception model and controller, no ROS), the reference; one torch
      thread, as in the nodes;
  (c) the per-stage compute floor, median ms per call: physics step, render, CNN inference
      (depth, RGB), controller (H-infinity, SAC), and each sensor's sum with its largest share;
  (d) realtime mode for at least --realtime-steps steps (--realtime-sensor, H-infinity):
      achieved rate, missed periods, late commands, frame-to-force latency p50 / p99 / max (the
      sim measures from the frame's stamp to the arrival of the force that answers it);
  (e) peak resident memory of every process, and its growth from the end of warm-up (10% of
      the wall time) to the end (95% of it) over a --memory-steps lockstep run;
  (f) the transport floor: one DDS hop of each message kind a step carries (point, wrench,
      joint states, depth and RGB images), --hop-trips round trips between two bare processes
      with the graph's executor, QoS and environment; each cell's transport per step is reported
      against its three-hop floor from the same run.
Each graph cell of (a) is also profiled from the sim's clocks: ms per step in resets, in the
frame -> force path (perception, controller, three DDS hops) and on the sim's side, each split
into compute (the floor of (c)) and what the graph adds; the report names the largest addition.
(d) and (e) size their episode counts from (a)'s mean episode length, 1.3x over, so they run
at least about the steps asked; the report gives the steps run.

Controllers: H-infinity is the cell's shipped default (cartpole_control/synthesis/hinf.py, "best"); SAC
is the shipped policy where one exists, else an untrained policy of the deployed shape (its
cost per step does not depend on its weights; the report says which). Writes OUT/bench.json
and OUT/bench.md; with --json the last stdout line is a JSON object with graph_steps_per_s and
inprocess_steps_per_s (each {sensor: {controller: value}}), realtime_missed, latency_ms_p99,
memory_growth_percent, hop_floor_ms ({kind: ms}) and transport_ms_per_step ({sensor:
{controller: ms}}).

Example:
  python scripts/bench.py --json
  python scripts/bench.py --sensors true depth --controllers hinf --episodes 10 --realtime-steps 2000 --memory-steps 20000
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# copies of cartpole_sim.cells.SENSORS and CONTROLLERS (test/test_scripts_cli.py checks them); the
# package is imported after parsing, so that --help needs neither ROS nor PyBullet
SENSORS = ("true", "depth", "rgb")
CONTROLLERS = ("hinf", "sac")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixation", type=float, default=1.0, help="l0 [m] of every measurement (default: 1.0)")
    ap.add_argument("--sensors", nargs="+", choices=SENSORS, default=list(SENSORS),
                    help="observations of the cells of (a) and (b) (default: all three)")
    ap.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS),
                    help="controllers of the cells of (a) and (b) (default: both)")
    ap.add_argument("--episodes", type=int, default=20, help="episodes per cell, graph and in-process")
    ap.add_argument("--stage-calls", type=int, default=500, help="calls per stage timing")
    ap.add_argument("--hop-trips", type=int, default=2000, help="round trips per message kind of the transport floor (f)")
    ap.add_argument("--realtime-steps", type=int, default=10_000, help="0 skips (d)")
    ap.add_argument("--realtime-sensor", choices=SENSORS, default="depth",
                    help="the observation of the realtime run (d) (default: depth)")
    ap.add_argument("--memory-steps", type=int, default=100_000, help="0 skips (e)")
    ap.add_argument("--memory-sensor", choices=SENSORS, default="depth",
                    help="the observation of the memory run (e) (default: depth)")
    ap.add_argument("--seed", type=int, default=0,
                    help="seed of the initial states of (a) and (b); (d) uses seed + 1, (e) seed + 2 (default: 0)")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS_DOMAIN_ID of the graphs (default: a free one for each; one another graph holds fails)")
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "bench"),
                    help="where bench.json and bench.md go (default: reports/bench)")
    ap.add_argument("--json", action="store_true",
                    help="end with one JSON line: graph_steps_per_s, inprocess_steps_per_s, realtime_missed, "
                         "latency_ms_p99, memory_growth_percent, hop_floor_ms and transport_ms_per_step")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    from cartpole_sim.experiments.bench import BenchSpec, run

    try:
        spec = BenchSpec(fixation_m=a.fixation, sensors=a.sensors, controllers=a.controllers, episodes=a.episodes,
                         stage_calls=a.stage_calls, hop_trips=a.hop_trips, realtime_steps=a.realtime_steps,
                         realtime_sensor=a.realtime_sensor, memory_steps=a.memory_steps,
                         memory_sensor=a.memory_sensor, seed=a.seed, domain_id=a.domain_id)
    except ValueError as e:
        ap.error(str(e))
    return run(spec, a.out, json_line=a.json)


if __name__ == "__main__":
    sys.exit(main())
