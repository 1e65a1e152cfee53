#!/usr/bin/env python3
"""Run the cartpole graph as separate processes and print its result.

Starts the sim node, the perception node (when the controller reads /cartpole/fixation) and
a controller node, each its own OS process, on a ROS_DOMAIN_ID no other graph on this host
holds (a free one unless --domain-id; printed with the line that shows the graph from another
terminal), discovery kept on this host; waits for the episodes; stops every process. The last stdout line is one JSON
object: episodes, mean_reward, success_rate, steps, steps_per_s, wall_s and the sim's counters.
Interrupted (SIGINT, SIGTERM), it stops every node and still prints that line for the episodes
finished, with "interrupted": true, then exits 130 (SIGINT) or 143 (SIGTERM).

With --live, a live view node serves the running graph over the Foxglove WebSocket protocol on
ws://localhost:8765 (--live-port): open Foxglove, Open connection > Foxglove WebSocket, that URL,
and import the layout cartpole_sim/live/foxglove_layout.json. The sim never waits for it; a slow or
absent client only loses messages. The JSON line then holds "live" (what it received, forwarded
and throttled, what DDS dropped before it, clients). A port in use exits 2 before any node starts.

Two at once (two terminals) never meet: each takes its own domain. A --domain-id another live
graph holds exits 3 at once, naming the holder and a free id; so does a domain on which the
sim finds another graph's nodes at start-up (one started by hand, or by another user).
Messages of another run are never acted on: the JSON line counts them in "foreign_total".

Examples:
  python scripts/run_graph.py --controller lqr --episodes 5
  python scripts/run_graph.py --controller lqr --sensor depth --fixation 0.8 --episodes 3
  python scripts/run_graph.py --controller zero --mode realtime --episodes 10
  python scripts/run_graph.py --controller lqr --sensor depth --episodes 2 --bag bags/depth_run
  python scripts/run_graph.py --controller hinf --sensor depth --episodes 100 --live
"""
from __future__ import annotations

import argparse
import json
import os
import sys

# Copies of the package's names (test/test_scripts_cli.py checks them); the package is imported
# after parsing, so that --help needs no ROS.
SENSORS = ("true", "depth", "rgb")  # cartpole_sim.cells.SENSORS
CONTROLLERS = ("zero", "lqr", "hinf", "excitation", "sac", "mpc", "scheduled")  # the keys of cartpole_sim.runtime.graph.CONTROLLERS
POLE_MODELS = ("point_mass", "uniform_rod")  # cartpole_sim.plant.model.POLE_MODELS


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", choices=sorted(CONTROLLERS), default="lqr",
                    help="zero: 0 N on every fixation; lqr: oracle LQR on the true joint states; hinf: the "
                         "shipped H-infinity controller for --fixation and --sensor; excitation: "
                         "u ~ U[-10, 10] N (system identification)")
    ap.add_argument("--sensor", choices=SENSORS, default="true",
                    help="what perception sees; depth/rgb also make the sim render those images")
    ap.add_argument("--fixation", type=float, default=1.0, help="fixation height l0 in (0, 1] m")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default="point_mass",
                    help="the simulated pole: point_mass (the paper's theory) or uniform_rod (the paper's "
                         "PyBullet pole) (default: point_mass)")
    ap.add_argument("--episodes", type=int, default=5, help="episodes to run (>= 1)")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                    help="lockstep: the sim steps when the force answering its frame arrives; realtime: it "
                         "steps on a 50 Hz wall clock, holding the latest force (default: lockstep)")
    ap.add_argument("--lockstep-timeout", type=float, default=1.0, metavar="S",
                    help="lockstep only: seconds the sim waits for the force answering a frame "
                         "before it steps with 0 N and counts a lockstep_timeout; raise it on a heavily "
                         "loaded machine (default: 1.0)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the initial states")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS_DOMAIN_ID for the graph, 0-101 (default: a free one, printed); one another "
                         "graph on this host holds exits 3")
    ap.add_argument("--shared-domain", action="store_true",
                    help="with --domain-id: join it even if another graph is there (no lock, no check "
                         "for its nodes); the run's id still keeps the graphs' messages apart")
    ap.add_argument("--timeout", type=float, default=None,
                    help="give up after this many seconds of wall time (default: none)")
    ap.add_argument("--bag", default=None, metavar="DIR",
                    help="record the run into this new rosbag2 directory (e.g. bags/run1)")
    ap.add_argument("--bag-chunk-size", type=int, default=1 << 20, metavar="BYTES",
                    help="MCAP chunk size of the recording (what a killed recorder can lose at most)")
    ap.add_argument("--images", choices=("none", "depth", "rgb", "both"), default=None,
                    help="images the sim renders and publishes (default: what --sensor needs)")
    ap.add_argument("--rt-priority", type=int, default=0,
                    help="realtime mode: SCHED_FIFO priority of the nodes, 0 for the default scheduler "
                         "(needs root or CAP_SYS_NICE; the result's 'scheduler' says what ran)")
    ap.add_argument("--hinf-method", choices=("best", "fullstate", "arxhk", "n4sid"), default=None,
                    help="--controller hinf: the identification method of the shipped controller "
                         "(default best: the cell's best-scoring shipped one, cartpole_control/synthesis/hinf.py)")
    ap.add_argument("--delay", type=int, default=0, metavar="PERIODS",
                    help="the controller answers each frame this many control periods late (0 N before; "
                         "the controller node's `delay` parameter, recorded in the bag; default 0)")
    ap.add_argument("--sac-recipe", choices=("shipped", "paper"), default="shipped",
                    help="--controller sac: the shipped policy or the one trained by the paper's protocol "
                         "(the sac node's `recipe`; default shipped)")
    ap.add_argument("--sac-policy", default=None, metavar="ZIP",
                    help="--controller sac: run this policy (scripts/train_sac.py's .zip; it must read what "
                         "--sac-recipe's policies read) instead of the cell's")
    ap.add_argument("--force-duty", type=float, default=1.0, metavar="D",
                    help="share of each period the sim applies the force for, from its start: 1 holds it "
                         "(default); 0.2 is the paper's code's actuator (the sim node's `force_duty`)")
    ap.add_argument("--live", action="store_true",
                    help="serve the running graph to Foxglove over WebSocket (ws://localhost:PORT, see "
                         "--live-port); the sim never waits for it")
    ap.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                    help="--live: the WebSocket port on 127.0.0.1 (default 8765); one in use exits 2")
    ap.add_argument("--live-image-rate", type=float, default=30.0, metavar="HZ",
                    help="--live: forward camera images at most this often per topic (default 30; 0: "
                         "every frame); the rest are counted as throttled")
    ap.add_argument("--quiet", action="store_true", help="hide the nodes' log lines")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error("--episodes must be >= 1")
    if not 0.0 < a.fixation <= 1.0:
        ap.error(f"--fixation must be in (0, 1], got {a.fixation}")
    if a.hinf_method and a.controller != "hinf":
        ap.error("--hinf-method applies to --controller hinf only")
    if a.delay < 0:
        ap.error(f"--delay must be >= 0 periods, got {a.delay}")
    if (a.live_port != 8765 or a.live_image_rate != 30.0) and not a.live:
        ap.error("--live-port and --live-image-rate apply with --live only")
    if not 1 <= a.live_port <= 65535:
        ap.error(f"--live-port must be in [1, 65535], got {a.live_port}")
    if not a.live_image_rate >= 0:
        ap.error(f"--live-image-rate must be >= 0, got {a.live_image_rate}")
    if a.domain_id is not None and not 0 <= a.domain_id <= 101:
        ap.error(f"--domain-id must be in [0, 101] (the ids ROS 2 documents as safe on Linux), got {a.domain_id}")
    if not a.lockstep_timeout > 0:
        ap.error(f"--lockstep-timeout must be > 0, got {a.lockstep_timeout}")
    if a.lockstep_timeout != 1.0 and a.mode != "lockstep":
        ap.error("--lockstep-timeout applies to --mode lockstep only")
    if not 0.0 < a.force_duty <= 1.0:
        ap.error(f"--force-duty must be in (0, 1], got {a.force_duty}")
    if (a.sac_policy or a.sac_recipe != "shipped") and a.controller != "sac":
        ap.error("--sac-recipe and --sac-policy apply to --controller sac only")
    if a.sac_policy and not os.path.exists(a.sac_policy):
        ap.error(f"--sac-policy: no such file {a.sac_policy}")
    if a.shared_domain and a.domain_id is None:
        ap.error("--shared-domain needs --domain-id")
    from cartpole_sim.runtime.domains import introspect_hint
    from cartpole_sim.runtime.graph import DomainInUse, GraphError, GraphInterrupted, GraphSpec, raise_on_signals, run_graph
    from cartpole_sim.runtime.ports import PortInUse, check_port_free

    spec = GraphSpec(controller=a.controller, sensor=a.sensor, fixation=a.fixation,
                     pole_model=a.pole_model, episodes=a.episodes, mode=a.mode, seed=a.seed,
                     domain_id=a.domain_id, shared_domain=a.shared_domain, rt_priority=a.rt_priority, bag=a.bag,
                     images=a.images, bag_chunk_size=a.bag_chunk_size, live=a.live,
                     live_port=a.live_port, live_image_rate_hz=a.live_image_rate,
                     controller_params={**({"method": a.hinf_method} if a.hinf_method else {}),
                                        **({"delay": a.delay} if a.delay else {}),
                                        **({"recipe": a.sac_recipe} if a.sac_recipe != "shipped" else {}),
                                        **({"policy_path": os.path.abspath(a.sac_policy)} if a.sac_policy else {})},
                     sim_params={**({"lockstep_timeout_s": a.lockstep_timeout} if a.mode == "lockstep" else {}),
                                 **({"force_duty": a.force_duty} if a.force_duty != 1.0 else {})})
    if a.bag and os.path.exists(a.bag) and os.listdir(a.bag):
        ap.error(f"--bag {a.bag} exists and is not empty; choose a new name")
    if a.live:
        try:
            check_port_free(a.live_port)
        except PortInUse as e:
            print(f"run_graph: {e}", file=sys.stderr)
            return 2
    raise_on_signals()

    def announce(domain_id: int, run_id: str) -> None:
        print(f"run_graph: ROS domain {domain_id}, run {run_id}; to see it from another terminal: "
              f"{introspect_hint(domain_id)}", file=sys.stderr, flush=True)
    try:
        result = run_graph(spec, timeout_s=a.timeout, log=None if a.quiet else sys.stderr, announce=announce)
    except DomainInUse as e:
        print(f"run_graph: {e}", file=sys.stderr)
        return 3
    except GraphError as e:
        print(f"run_graph: {e}", file=sys.stderr)
        return 1
    except GraphInterrupted as e:
        done = e.result["episodes"] if e.result else 0
        print(f"run_graph: interrupted ({e}); all nodes stopped; {done} episodes finished", file=sys.stderr)
        if e.result:
            print(json.dumps(summary_line(e.result)))
        return 128 + e.signum
    print(json.dumps(summary_line(result)))
    return 0


def summary_line(result: dict) -> dict:
    """The sim's summary as the last stdout line gives it: per-episode results left out (their
    standard error of the mean kept as "stderr"), the controller's counters flattened."""
    import statistics

    result = dict(result)
    steps = [r["steps"] for r in result.pop("results", None) or []]
    result["stderr"] = statistics.stdev(steps) / len(steps) ** 0.5 if len(steps) > 1 else None
    stats = result.pop("controller_stats", {})
    result["controller_resets"] = stats.get("resets")
    for key in ("reset_races", "measurements_rejected", "events_rejected", "dropped_before_start"):
        result[key] = stats.get(key)
    result["repeated_answers"] = stats.get("repeated")  # answers sent again for a frame sent again
    perception = result.pop("perception_stats", None)
    if perception is not None:
        result["rejected_images"] = perception.get("rejected_images")
        result["rejected_joint_states"] = perception.get("rejected_joint_states")
        result["perception_infer_ms"] = perception.get("infer_ms_mean")
    live = result.pop("live_stats", None)
    if live is not None:
        result["live"] = {k: live.get(k) for k in ("port", "received", "forwarded", "throttled", "missed",
                                                    "derived", "connections", "clients_peak",
                                                    "slow_client_warnings")}
    return result


if __name__ == "__main__":
    sys.exit(main())
