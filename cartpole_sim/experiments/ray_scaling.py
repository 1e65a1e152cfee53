"""How the ray backend scales: cells per hour on 1, 2, 3 Ray nodes of one host, against the local
backend, and what would dominate on 100 machines (issue 36, item 6).

Every configuration runs the same fresh grid (true-z H-infinity cells) through ``run_sweep``:
the local backend with one worker (the per-cell baseline), then a ``ray.cluster_utils.Cluster``
whose head has no CPUs and whose 1-3 worker nodes have one CPU each (a true-z cell asks for one,
sweep.CELL_CPUS), each node with its own scratch directory, so every bag travels back through
the driver's inbox as it would between machines. Cluster start-up is timed apart from the
sweep. The per-cell overhead of the ray backend is (ray wall on one node - local wall with one
worker) / cells; the bag bytes per cell and the inbox's transfer rate feed the extrapolation.
"""
from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
import time

from cartpole_sim.experiments.ray_backend import SCRATCH_ENV
from cartpole_sim.experiments.sweep import SweepOptions, grid, run_sweep


def _bag_bytes(records: list[dict]) -> list[int]:
    out = []
    for r in records:
        total = 0
        for base, _, files in os.walk(r["bag"]):
            total += sum(os.path.getsize(os.path.join(base, f)) for f in files)
        out.append(total)
    return out


def measure(nodes=(1, 2, 3), cells: int = 6, episodes: int = 10, work: str | None = None, log=print) -> dict:
    """Run the grid of `cells` true-z H-infinity cells (l0 1.0, seeds 0..cells-1, `episodes`
    each) on the local backend and on clusters of each count in `nodes`; returns the figures."""
    import ray
    from ray.cluster_utils import Cluster

    work = work or tempfile.mkdtemp(prefix="cartpole_ray_scaling_")
    grid_cells = grid([1.0], ["true"], ["hinf"], list(range(cells)), episodes)
    rows = []
    t0 = time.monotonic()
    local = run_sweep(grid_cells, os.path.join(work, "local"), SweepOptions("local", workers=1))
    local_s = time.monotonic() - t0
    rows.append({"backend": "local", "nodes": 1, "wall_s": local_s, "cells_per_hour": cells * 3600 / local_s})
    log(f"local, 1 worker: {local_s:.1f} s")
    rewards = [r["rewards"] for r in local]
    bag_bytes = _bag_bytes(local)
    here = os.getcwd()
    os.chdir(work)  # Ray puts the driver's directory first on its workers' sys.path
    try:
        for k in nodes:
            t0 = time.monotonic()
            cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
            for i in range(k):
                scratch = os.path.join(work, f"c{k}_node{i}")
                os.makedirs(scratch)
                cluster.add_node(num_cpus=1, env_vars={SCRATCH_ENV: scratch})
            ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
            startup_s = time.monotonic() - t0
            try:
                t0 = time.monotonic()
                recs = run_sweep(grid_cells, os.path.join(work, f"ray{k}"), SweepOptions("ray"),
                                 bag_root=os.path.join(work, f"ray{k}_bags"))
                wall = time.monotonic() - t0
            finally:
                ray.shutdown()
                cluster.shutdown()
            same = [r["rewards"] for r in recs] == rewards
            rows.append({"backend": "ray", "nodes": k, "wall_s": wall, "cells_per_hour": cells * 3600 / wall,
                         "cluster_startup_s": startup_s, "rewards_equal_local": same,
                         "cells_per_node": _per_node(recs)})
            log(f"ray, {k} node(s): {wall:.1f} s (cluster start {startup_s:.1f} s), rewards equal local: {same}")
    finally:
        os.chdir(here)
    inbox_mb_s = _inbox_rate(work)
    shutil.rmtree(work, ignore_errors=True)
    one = next(r for r in rows if r["backend"] == "ray" and r["nodes"] == 1)
    return {"cells": cells, "episodes": episodes, "cell": "hinf, true z, l0 1.0", "rows": rows,
            "overhead_s_per_cell": (one["wall_s"] - local_s) / cells,
            "bag_bytes_per_cell": sum(bag_bytes) / len(bag_bytes), "inbox_mb_per_s": inbox_mb_s,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"}


def _per_node(records: list[dict]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in records:
        out[r["node"]] = out.get(r["node"], 0) + 1
    return out


def _inbox_rate(work: str, megabytes: int = 256) -> float:
    """MB/s of a bag of `megabytes` sent through ship_bag to an Inbox actor on a local Ray
    instance (one host: the object store's copies, not a network)."""
    import ray

    from cartpole_sim.experiments.ray_backend import Inbox, ship_bag

    bag = os.path.join(work, "big_bag")
    os.makedirs(bag)
    with open(os.path.join(bag, "bag_0.mcap"), "wb") as f:
        for _ in range(megabytes):
            f.write(os.urandom(1 << 20))
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        inbox = ray.remote(Inbox).options(num_cpus=0).remote(os.path.join(work, "inbox"))
        t0 = time.monotonic()
        ship_bag(inbox, "big", bag)
        return megabytes / (time.monotonic() - t0)
    finally:
        ray.shutdown()


def extrapolate(fig: dict, machines: int = 100, cores: int = 16, network_mb_s: float = 117.0) -> dict:
    """Cells per hour on `machines` nodes of `cores` CPUs, each running cores / CELL_CPUS cells at
    the one-node rate measured here, against what the driver can take in: the bags at the inbox
    rate measured or `network_mb_s` (1 Gbit/s), whichever is less. Assumes cells scale with
    cores on a node (they share nothing but the node's CPUs) and scheduling per cell stays at
    the overhead measured here."""
    one = next(r for r in fig["rows"] if r["backend"] == "ray" and r["nodes"] == 1)
    cluster_rate = one["cells_per_hour"] * machines * cores
    ingest = min(fig["inbox_mb_per_s"], network_mb_s) * 1e6 * 3600
    bag_limit = ingest / fig["bag_bytes_per_cell"]
    return {"machines": machines, "cores": cores, "cells_per_hour_compute": cluster_rate,
            "cells_per_hour_bag_limit": bag_limit,
            "dominates": "bag transfer to the driver" if bag_limit < cluster_rate else "the cells",
            "image_bag_bytes_note": "an image cell with --bag-images is several hundred MB"}


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.1f}"


def write_report(fig: dict, out_dir: str) -> None:
    """scaling.json, scaling.md and scaling.png in out_dir."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    fig = {**fig, "extrapolation": extrapolate(fig)}
    with open(os.path.join(out_dir, "scaling.json"), "w") as f:
        json.dump(fig, f, indent=1)
    ray_rows = [r for r in fig["rows"] if r["backend"] == "ray"]
    local = fig["rows"][0]
    p, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot([r["nodes"] for r in ray_rows], [r["cells_per_hour"] for r in ray_rows], "o-", label="ray backend")
    ax.axhline(local["cells_per_hour"], color="gray", ls="--", label="local backend, 1 worker")
    ax.set_xlabel("Ray worker nodes (1 CPU each, one 2-core host)")
    ax.set_ylabel("cells per hour")
    ax.set_xticks([r["nodes"] for r in ray_rows])
    ax.legend()
    ax.set_title(f"{fig['cells']} cells of {fig['episodes']} episodes ({fig['cell']})", fontsize=9)
    p.tight_layout()
    p.savefig(os.path.join(out_dir, "scaling.png"), dpi=120)
    ex = fig["extrapolation"]
    lines = ["# Ray backend: scaling on one host", "",
             f"`python scripts/ray_scaling.py` (cartpole_sim/experiments/ray_scaling.py), {fig['machine']}. "
             f"{fig['cells']} cells of {fig['episodes']} episodes ({fig['cell']}), fresh each time; each Ray "
             "worker node has 1 CPU and its own scratch directory, so every bag travels back through the "
             "driver's inbox. Figure: scaling.png.", "",
             "| backend | nodes | wall [s] | cells per hour | cluster start [s] | rewards equal local | cells per node |",
             "|---|---|---|---|---|---|---|"]
    for r in fig["rows"]:
        lines.append(f"| {r['backend']} | {r['nodes']} | {r['wall_s']:.1f} | {r['cells_per_hour']:.0f} | "
                     f"{_fmt(r.get('cluster_startup_s'))} | {r.get('rewards_equal_local', '-')} | "
                     f"{', '.join(str(v) for v in r.get('cells_per_node', {}).values()) or '-'} |")
    lines += ["", f"Overhead of the ray backend over the local one: **{fig['overhead_s_per_cell']:.2f} s a cell** "
              f"(one node against one worker; target < 2 s). Bag per cell: {fig['bag_bytes_per_cell'] / 1e6:.2f} MB; "
              f"the inbox takes {fig['inbox_mb_per_s']:.0f} MB/s on this host.", "",
              "## On 100 machines (extrapolated, not measured)", "",
              f"{ex['machines']} machines of {ex['cores']} CPUs at the one-node rate above: "
              f"{ex['cells_per_hour_compute']:,.0f} cells per hour of compute; the driver can take in the bags of "
              f"{ex['cells_per_hour_bag_limit']:,.0f} cells per hour (the lesser of the inbox rate and 1 Gbit/s). "
              f"What dominates for these cells: **{ex['dominates']}**. Image cells recorded with --bag-images "
              "carry several hundred MB each: there the bag transfer, through one driver, dominates long before "
              "100 machines, and shared storage (or leaving images out of the bags, the default) is the remedy.",
              ""]
    with open(os.path.join(out_dir, "scaling.md"), "w") as f:
        f.write("\n".join(lines))
