"""SAC's local loop study with its graph check: the linearized policies run through the ROS graph
as controllers of their own (issue 34, item 2), beside the analysis of
cartpole_control/studies/local_loops.py.

``run_study`` computes the loop rows and the in-process long-horizon check, writes each true-z
point-mass policy's linearization as a controller file (local_loops.save_linearized) and runs
it, through the sweep driver, as an H-infinity node's controller (``controller_path``) for
`graph_episodes` episodes, then writes reports/limits/. The graph runs are stored like any
sweep's (STORE/cells.jsonl, provenance-keyed: a rerun reuses them).
"""
from __future__ import annotations

import os
import shutil


from cartpole_sim.bags.reader import BagReader
from cartpole_sim.cells import FIXATIONS, cell_name
from cartpole_sim.result_store import ResultStore, cache_key, combine, file_digest

from cartpole_control.sysid.closed_loop import FIR_TAPS
from cartpole_sim.experiments.sweep import Cell, SweepOptions, run_sweep
from cartpole_sim.runtime.graph import GraphSpec, run_graph

PROBE_N = 0.5  # probe amplitude [N] of the data check (5% of the force limit)
PROBE_TAPS = FIR_TAPS  # FIR length of the identified T [steps]
PROBE_SKIP = 50  # steps of each episode's start left out (the initial state's transient)


def graph_rows(store_dir: str, episodes: int, fixations=FIXATIONS) -> list[dict]:
    """One row per l0: the linearized true-z policy through the graph (seed 0)."""
    from cartpole_control.studies.local_loops import save_linearized

    cells = []
    for l0 in fixations:
        path = save_linearized("true", l0, "point_mass", os.path.join(store_dir, "controllers",
                                                                      f"sac_linearized_true_l0_{l0:.2f}.json"))
        cells.append(Cell(float(l0), "true", "hinf", 0, episodes, controller_file=path, label="sac_linearized"))
    records = run_sweep(cells, store_dir, SweepOptions(workers=1), bag_root=os.path.join(store_dir, "bags"))
    return [{"l0": r["fixation"], "controller": "sac_linearized", "episodes": len(r["rewards"]),
             "mean_reward": r["mean_reward"], "success_rate": r["success_rate"]} for r in records]


def t_inf_from_bag(bag: str, seed: int, amplitude_n: float = PROBE_N, taps: int = PROBE_TAPS,
                   skip: int = PROBE_SKIP) -> float:
    """||T||inf identified from a probed run's bag (sysid/closed_loop.py): the probe of each
    episode regenerated from its number and length, T the FIR from it to u - r."""
    from cartpole_control.sysid.closed_loop import fir_hinf, fit_fir
    from cartpole_control.sysid.excitation import probe_sequence

    probes, outs = [], []
    for ep in BagReader(bag).episodes():
        r = probe_sequence(seed, ep.index, len(ep.u), amplitude_n)
        if len(ep.u) > skip + 10:
            probes.append(r)
            outs.append(ep.u - r)
    return fir_hinf(fit_fir(probes, outs, taps, skip))


def probe_key(r: dict, episodes: int, seed: int = 0) -> tuple[str, str, dict]:
    """(name, key, controller parameters) of a loop row's probed run: the key names the probe,
    the episodes and the digests of the files the run loads (the controller, and the CNN)."""
    from cartpole_control.sac.policy import policy_path
    from cartpole_control.synthesis.hinf import CONTROLLER_DIR
    from cartpole_perception.estimator import model_path

    params = {"probe_amplitude": PROBE_N, "probe_seed": seed}
    if r["controller"] == "hinf":
        params["controller_path"] = os.path.join(CONTROLLER_DIR, r["hinf_file"])
        controller_file = params["controller_path"]
    else:
        controller_file = policy_path(r["sensor"], r["l0"], r["plant"])
    files = [controller_file] + ([model_path(r["sensor"], r["l0"])] if r["sensor"] != "true" else [])
    name = f"{r['controller']}_{cell_name(r['sensor'], r['l0'], r['plant'])}"
    key = cache_key(f"probe|{name}|{PROBE_N}|{seed}|{episodes}|{PROBE_TAPS}|{PROBE_SKIP}", "-",
                    combine(*(file_digest(f) for f in files)))
    return name, key, params


def data_rows(rows: list[dict], store_dir: str, episodes: int, seed: int = 0,
              sensors=("true", "depth", "rgb")) -> None:
    """For every row of a stable local loop (studies/local_loops.loop_rows) of `sensors`: run the
    cell's controller (the shipped SAC policy, or the row's H-infinity file) through the graph with
    the probe, record it, and set the row's t_inf_from_data (and data_episodes). Results are kept
    in STORE/probe_rows.jsonl, keyed by the controller's and the CNN's files, the probe and the
    episodes, so a rerun runs only what changed. On an image cell the identified T includes the
    CNN's error, which the linearized loop takes as the identity."""
    store = ResultStore(os.path.join(store_dir, "probe_rows.jsonl"))
    for r in rows:
        if not r["stable"] or r["sensor"] not in sensors:
            continue
        name, key, params = probe_key(r, episodes, seed)
        hit = store.get(key)
        if hit is None:
            bag = os.path.join(store_dir, "probe_bags", name)
            if os.path.exists(bag):
                shutil.rmtree(bag)
            os.makedirs(os.path.dirname(bag), exist_ok=True)
            run_graph(GraphSpec(controller=r["controller"], sensor=r["sensor"], fixation=r["l0"], pole_model=r["plant"],
                                episodes=episodes, seed=seed, bag=bag, controller_params=params), timeout_s=1800)
            hit = store.put({"key": key, "t_inf_from_data": t_inf_from_bag(bag, seed)})
        r["t_inf_from_data"] = hit["t_inf_from_data"]
        r["data_episodes"] = episodes


TAPS_GRID = (200, 300, 450)  # FIR lengths of the taps ablation [steps] (episodes last <= 500)


def taps_ablation(out_dir: str, store_dir: str, taps_grid=TAPS_GRID, seed: int = 0) -> list[dict]:
    """||T||inf from data against the FIR's length, on the probed bags a data check left in
    STORE/probe_bags, beside the linearized loop's ||T||inf and its first-200-taps view (from
    OUT/limits.json); writes OUT/fir_taps.{md,json}. Runs no graph."""
    import json

    with open(os.path.join(out_dir, "limits.json")) as f:
        cells = json.load(f)["cells"]
    rows = []
    for c in cells:
        bag = os.path.join(store_dir, "probe_bags", f"{c['controller']}_{cell_name(c['sensor'], c['l0'], c['plant'])}")
        if not c["stable"] or not os.path.isdir(bag):
            continue
        by_taps = {}
        for taps in taps_grid:
            try:
                by_taps[str(taps)] = t_inf_from_bag(bag, seed, taps=taps)
            except ValueError:  # too few samples for the taps
                by_taps[str(taps)] = None
        rows.append({k: c[k] for k in ("plant", "sensor", "l0", "controller", "t_inf")} |
                    {"t_inf_fir200": c.get("t_inf_fir"), "t_inf_from_data": by_taps})
    lines = ["# The data check against the FIR's length", "",
             "`python scripts/local_loops.py --taps-ablation` (cartpole_sim/experiments/local_loops_graph.py): "
             "||T||inf identified from the same probed bags (reports/limits/limits.md's data check) with FIRs of "
             f"{', '.join(map(str, taps_grid))} taps, beside the linearized loop's ||T||inf and what its own first 200 "
             "taps hold. Where the linearized loop has a slow mode (the rod's H-infinity loops) the figure climbs "
             "toward ||T||inf as the FIR grows; where it does not (the point mass, true z and depth) it stays; "
             "an FIR nearly as long as the episodes is ill-conditioned on the short, noisy RGB episodes.", "",
             "| plant | sensor | l0 | controller | ‖T‖∞ | first 200 taps | " +
             " | ".join(f"from data, {t} taps" for t in taps_grid) + " |",
             "|---|---|---|---|---|---|" + "---|" * len(taps_grid)]
    for r in rows:
        vals = " | ".join("-" if r["t_inf_from_data"][str(t)] is None else f"{r['t_inf_from_data'][str(t)]:.2f}"
                          for t in taps_grid)
        lines.append(f"| {r['plant']} | {r['sensor']} | {r['l0']:.1f} | {r['controller']} | {r['t_inf']:.2f} | "
                     f"{'-' if r['t_inf_fir200'] is None else format(r['t_inf_fir200'], '.2f')} | {vals} |")
    with open(os.path.join(out_dir, "fir_taps.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(out_dir, "fir_taps.json"), "w") as f:
        json.dump({"taps": list(taps_grid), "rows": rows}, f, indent=1)
    return rows


def run_study(out_dir: str, command: str, long_episodes: int, long_steps: int, graph_episodes: int,
              store_dir: str, cells=None, progress=None, data_episodes: int = 0) -> dict:
    """Everything scripts/local_loops.py reports; returns {"cells", "long_horizon", "graph"}."""
    from cartpole_control.studies.local_loops import long_horizon, loop_rows, write_report

    rows = loop_rows(cells)
    if data_episodes:
        data_rows(rows, store_dir, data_episodes)
    long = long_horizon(episodes=long_episodes, steps=long_steps, progress=progress) if long_episodes else []
    graph = graph_rows(store_dir, graph_episodes) if graph_episodes else []
    write_report(rows, long, out_dir, command, graph)
    return {"cells": rows, "long_horizon": long, "graph": graph}
