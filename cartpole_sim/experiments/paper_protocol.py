"""Tab. 1's H-infinity column by the paper's protocol (issue 31, item 5; Appendix E).

The paper reports, per cell, the median over seven random datasets of 20,000 samples of the
cell's own perceived z, each identified by ARXHK and closed by the H-infinity controller of the
observation's epsilon. Here, per cell (sensor, l0, plant) and named pipeline (``PIPELINES``):

1. ``design_controller``: the seven controllers, identified and synthesized in-process (cached
   by code, data and pipeline), each checked for internal stability with the true ZOH
   linearization and measured for its maximum stabilized angle (bisection from rest, with the
   cell's real renderer and CNN), and written as a controller file;
2. ``protocol_cells``: one sweep cell per controller file, so each runs EPISODES episodes
   through the ROS graph (cartpole_sim/experiments/sweep.py), recorded and scored from its bag;
3. ``protocol_entries``: the cell's median reward over its seven controllers, beside the
   paper's H-infinity number and our best shipped controller, stored as
   reports/control/paper_protocol.json (the schema of issue 31).

Pipelines, both on the Sec. 3.2 data (its 15 deg stop) with Appendix E's epsilon and nu = 1:
``paper`` is Appendix B as written (variant appendix_b, p = 10, n = 4); ``orders`` is the
smallest change of it found to stabilize: the OKID route (sysid/arxhk.py) with the ARX order p
chosen once per observation at l0 = 1.0, as Appendix E chooses epsilon, and held for every l0
(``choose_order``). A longer ARX memory lets the equation-error fit absorb the CNN's coloured
error (a long ARX approximates a model with a noise filter), while on exact true z a long one
is over-parameterized: so p depends on the observation. Both are named beside every number.

Why one module of about 380 lines: the protocol's stages (the order choice, the designs, the
graph runs, the report) share its cache keys and its loop over cells, and read top to bottom
as the protocol goes.
"""
from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import control
import numpy as np
from tqdm import tqdm

from cartpole_sim.cells import DEFAULT_POLE_MODEL, FIXATIONS, SENSORS, cell_name
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.paper import paper_tab1
from cartpole_sim.result_store import REPO_ROOT
from cartpole_sim.experiments.sweep import Cell, SweepOptions, run_sweep, sweep_store

from cartpole_control.sysid.cell_data import SYSID_ROOT, CellData, load_cell, require_cells
from cartpole_control.synthesis.design import design, max_angle
from cartpole_control.studies.design_rows import DESIGN_ROW_SOURCES, perception_digest
from cartpole_control.synthesis.hinf import save_controller
from cartpole_control.synthesis.hinf_synthesis import PAPER_EPSILON
from cartpole_control.studies.result_cache import ResultCache, cache_key, combine, source_digest
from cartpole_control.sysid import arxhk
from cartpole_control.sysid.trajectories import take_budget

SAMPLES = 20000  # Appendix E: each dataset's size
DATASETS = 7  # Appendix E: the median is over seven datasets
EPISODES = 100  # Tab. 1: episodes per controller
PAPER_TAB1 = paper_tab1()  # (l0, sensor, controller) -> (mean reward, success rate)
PROTOCOL_SOURCES = DESIGN_ROW_SOURCES + ("cartpole_sim/experiments/paper_protocol.py",)

ORDER_GRID = (10, 20, 30, 40, 50, 60, 70)  # ARX orders p the `orders` pipeline chooses from
CHOICE_FIXATION = 1.0  # Appendix E: weights (here also p) chosen at l0 = 1.0, then held


@dataclass(frozen=True)
class Pipeline:
    """A named ARXHK route: arxhk.fit keywords; with choose_order, p is chosen per observation
    at CHOICE_FIXATION from ORDER_GRID (choose_order) and held for every l0."""

    label: str
    fit: dict = field(default_factory=dict)
    choose_order: bool = False


PIPELINES: dict[str, Pipeline] = {
    "paper": Pipeline("Appendix B as written: ARX p = 10 read as the observer, Ho-Kalman n = 4",
                      {"variant": "appendix_b"}),
    "orders": Pipeline("OKID route (sysid/arxhk.py), n = 4, ARX order p chosen once per observation at l0 = 1.0 "
                       "(the paper: p = 10 for all)", {}, choose_order=True),
}


def paper_weights(sensor: str) -> tuple[float, float]:
    """(epsilon, nu): Appendix E's epsilon of the observation (true z 5e-3, both CNNs 1e-6) and
    nu = 1, the paper's weights for every pipeline here."""
    return PAPER_EPSILON[sensor], 1.0


def controller_file(directory: str, pipeline: str, sensor: str, fixation_m: float, dataset: int,
                    pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """directory/<pipeline>/hinf_<cell>_ds<k>.json."""
    return os.path.join(directory, pipeline, f"hinf_{cell_name(sensor, fixation_m, pole_model)}_ds{dataset}.json")


def dataset_trajectories(cell: CellData, dataset: int, samples: int = SAMPLES):
    """The dataset-th random budget of `samples` samples of the cell (whole trajectories in the
    order of seed `dataset`), as Appendix E draws them; all of them if the cell holds fewer."""
    return take_budget(cell.trajs, min(samples, cell.samples), np.random.default_rng(dataset))


def _key(what: str, cell: CellData, sensor: str, fixation_m: float) -> str:
    return cache_key(what, source_digest(PROTOCOL_SOURCES), combine(cell.digest, *perception_digest([sensor], fixation_m)))


def order_row(cache: ResultCache, cell: CellData, sensor: str, p: int, dataset: int,
              params: CartpoleParams = CartpoleParams(), samples: int = SAMPLES) -> dict:
    """One design of the order choice (cached): stable with the true linearization or not."""
    eps, nu = paper_weights(sensor)
    key = _key(f"paper_protocol_order|{params.pole_model}|{sensor}|{CHOICE_FIXATION:.2f}|p{p}|{dataset}|{samples}"
               f"|eps{eps:g}|nu{nu:g}", cell, sensor, CHOICE_FIXATION)
    row = cache.get(key)
    if row is not None:
        return row
    row = {"key": key, "sensor": sensor, "p": p, "dataset": dataset}
    try:
        _, rec = design(arxhk.fit(dataset_trajectories(cell, dataset, samples), p=p), eps, CHOICE_FIXATION, params,
                        noise_weight=nu)
    except (ValueError, RuntimeError) as e:
        return cache.put({**row, "stable": False, "error": str(e)})
    return cache.put({**row, "stable": bool(rec["stable_with_true"])})


def choose_order(rows: Sequence[dict]) -> int:
    """The p whose designs at l0 = 1.0 are most often stable with the true linearization;
    ties go to the smaller p (the paper's rule for epsilon, applied to p)."""
    counts = {}
    for r in rows:
        counts[r["p"]] = counts.get(r["p"], 0) + int(r["stable"])
    return min(counts, key=lambda p: (-counts[p], p))


def design_controller(cache: ResultCache, cell: CellData, sensor: str, fixation_m: float, pipeline: str,
                      dataset: int, directory: str, params: CartpoleParams = CartpoleParams(),
                      order: int | None = None, samples: int = SAMPLES) -> dict:
    """One of a cell's seven controllers (cached): identified on its dataset by the pipeline
    (with ARX order `order` where the pipeline chooses it), synthesized with the paper's
    weights, checked with the true linearization, its max stabilized angle [deg] (0 when
    unstable with the true plant), and its controller file (written again from the cache if it
    is missing)."""
    pipe = PIPELINES[pipeline]
    if pipe.choose_order and order is None:
        raise ValueError(f"pipeline {pipeline!r} needs the chosen ARX order")
    fit = {**pipe.fit, **({"p": int(order)} if pipe.choose_order else {})}
    eps, nu = paper_weights(sensor)
    key = _key(f"paper_protocol|{params.pole_model}|{sensor}|{fixation_m:.2f}|{pipeline}|{sorted(fit.items())}"
               f"|{dataset}|{samples}|eps{eps:g}|nu{nu:g}", cell, sensor, fixation_m)
    path = controller_file(directory, pipeline, sensor, fixation_m, dataset, params.pole_model)
    row = cache.get(key)
    if row is not None and (row.get("controller") is None or os.path.exists(path)):
        return row
    if row is not None:  # cached, but the file went: write it again from the row
        k = row["controller"]
        save_controller(path, control.ss(k["A"], k["B"], k["C"], k["D"], k["dt_s"]), row["record"])
        return row
    data = dataset_trajectories(cell, dataset, samples)
    row = {"key": key, "sensor": sensor, "fixation": fixation_m, "pole_model": params.pole_model,
           "pipeline": pipeline, "fit": fit, "dataset": dataset, "epsilon": eps, "noise_weight": nu,
           "samples": int(sum(t.samples for t in data)), "controller": None}
    try:
        model = arxhk.fit(data, **fit)
        d, rec = design(model, eps, fixation_m, params, noise_weight=nu)
    except (ValueError, RuntimeError) as e:  # too little data for the order; no controller
        return cache.put({**row, "stable": False, "max_angle_deg": 0.0, "error": str(e)})
    stable = bool(rec["stable_with_true"])
    angle = max_angle(d.K, fixation_m, sensor, params=params) if stable else 0.0
    record = {"fixation": fixation_m, "sensor": sensor, "pole_model": params.pole_model, "method": "arxhk",
              "pipeline": pipeline, "pipeline_label": pipe.label, "fit": fit, "dataset": dataset,
              "samples": row["samples"], **rec, "max_angle_deg": angle, "model": model.to_dict(), "data_sensor": sensor}
    K = {"A": np.asarray(d.K.A).tolist(), "B": np.asarray(d.K.B).tolist(), "C": np.asarray(d.K.C).tolist(),
         "D": np.asarray(d.K.D).tolist(), "dt_s": float(d.K.dt)}
    save_controller(path, d.K, record)
    return cache.put({**row, "stable": stable, "max_angle_deg": angle, "hinf_T": rec["hinf_T"],
                      "bound": rec["bound"], "controller": K, "record": record})


def protocol_cells(rows: Sequence[dict], directory: str, episodes: int = EPISODES, seed: int = 0) -> list[Cell]:
    """One sweep cell per controller that exists (a design with no controller runs nothing: it
    scores 0), labelled <pipeline>_ds<k>."""
    return [Cell(r["fixation"], r["sensor"], "hinf", seed, episodes, r["pole_model"],
                 controller_file=controller_file(directory, r["pipeline"], r["sensor"], r["fixation"], r["dataset"],
                                                 r["pole_model"]),
                 label=f"{r['pipeline']}_ds{r['dataset']}")
            for r in rows if r.get("controller") is not None]


def median_se(rewards: Sequence[float], draws: int = 2000, seed: int = 0) -> float:
    """Bootstrap standard error of the median of `rewards` (the seven controllers' means)."""
    x = np.asarray(rewards, float)
    rng = np.random.default_rng(seed)
    return float(np.std(np.median(rng.choice(x, size=(draws, len(x))), axis=1)))


def protocol_entries(rows: Sequence[dict], records: Sequence[dict], shipped: Callable[[str, float, str], dict | None]
                     = lambda s, f, pm: None) -> list[dict]:
    """One entry per (cell, pipeline): the seven controllers' stability with the true
    linearization, graph mean rewards (0 for a dataset that gave no controller), max angles,
    the median and its standard error, beside the paper's H-infinity number and `shipped`'s
    (sensor, l0, plant) -> our best shipped controller's sweep record."""
    by_label = {(r["sensor"], r["fixation"], r["pole_model"], r["label"]): r for r in records if r.get("label")}
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["sensor"], r["fixation"], r["pole_model"], r["pipeline"]), []).append(r)
    out = []
    for (sensor, l0, pm, pipeline), rs in groups.items():
        rs = sorted(rs, key=lambda r: r["dataset"])
        runs = [by_label.get((sensor, l0, pm, f"{pipeline}_ds{r['dataset']}")) for r in rs]
        if any(r.get("controller") is not None and g is None for r, g in zip(rs, runs)):
            continue  # a controller not yet run through the graph
        rewards = [float(g["mean_reward"]) if g else 0.0 for g in runs]
        best = shipped(sensor, l0, pm)
        out.append({"sensor": sensor, "l0": l0, "pole_model": pm, "samples": int(np.median([r["samples"] for r in rs])),
                    "method": f"arxhk_{pipeline}", "pipeline": PIPELINES[pipeline].label, "fit": rs[0]["fit"],
                    "stable": [bool(r["stable"]) for r in rs], "rewards": rewards,
                    "max_angle_deg": [float(r["max_angle_deg"]) for r in rs],
                    "episodes": [int(g["episodes"]) if g else 0 for g in runs],
                    "median_reward": float(np.median(rewards)), "median_se": median_se(rewards),
                    "paper_hinf": PAPER_TAB1.get((l0, sensor, "hinf"), (None,))[0],
                    "shipped_best": None if best is None else {"mean_reward": best["mean_reward"],
                                                               "stderr": best.get("stderr")}})
    return sorted(out, key=lambda e: (e["pole_model"], e["method"], SENSORS.index(e["sensor"]), -e["l0"]))


def protocol_table(entries: Sequence[dict]) -> str:
    """Markdown: per plant and pipeline, a row per cell."""
    lines = ["| plant | pipeline | sensor | l0 | samples | stable | median max angle [deg] "
             "| median reward (se) | paper H-inf | ours, best shipped |", "|---|---|---|---|---|---|---|---|---|---|"]
    for e in entries:
        paper = "-" if e["paper_hinf"] is None else f"{e['paper_hinf']:.1f}"
        best = "-" if e["shipped_best"] is None else f"{e['shipped_best']['mean_reward']:.1f}"
        lines.append(f"| {e['pole_model'].replace('_', ' ')} | {e['method']} | {e['sensor']} | {e['l0']:.1f} "
                     f"| {e['samples']:,} | {sum(e['stable'])}/{len(e['stable'])} "
                     f"| {np.median(e['max_angle_deg']):.2f} | {e['median_reward']:.1f} ({e['median_se']:.1f}) "
                     f"| {paper} | {best} |")
    return "\n".join(lines)


def target_lines(entries: Sequence[dict]) -> list[str]:
    """Issue 31's targets, checked per plant and pipeline from the entries: stable on at least 5
    of 7 datasets in every cell; the median at or above the paper's H-infinity number within 2
    standard errors in every cell; the paper's three trends (sweep_report.trends, the median as
    the cell's mean and its se as the standard error)."""
    from cartpole_sim.experiments.sweep_report import trends

    lines = []
    for pm, method in dict.fromkeys((e["pole_model"], e["method"]) for e in entries):
        sel = [e for e in entries if (e["pole_model"], e["method"]) == (pm, method)]
        stable = [e for e in sel if sum(e["stable"]) >= 5]
        unstable = [f"{e['sensor']} {e['l0']:.1f} ({sum(e['stable'])}/{len(e['stable'])})" for e in sel
                    if sum(e["stable"]) < 5]
        vs = [e for e in sel if e["paper_hinf"] is not None]
        below = [f"{e['sensor']} {e['l0']:.1f} ({e['median_reward']:.1f} against {e['paper_hinf']:.1f})" for e in vs
                 if e["median_reward"] + 2 * e["median_se"] < e["paper_hinf"]]
        lines += [f"- {pm.replace('_', ' ')}, `{method}`: stable on >= 5 of 7 datasets in {len(stable)} of "
                  f"{len(sel)} cells" + (f" (not: {', '.join(unstable)})" if unstable else ""),
                  f"  - at or above the paper within 2 se in {len(vs) - len(below)} of {len(vs)} cells"
                  + (f" (below: {', '.join(below)})" if below else "")]
        cells = [{"fixation": e["l0"], "sensor": e["sensor"], "controller": method, "pole_model": pm,
                  "mean_reward": e["median_reward"], "stderr": e["median_se"]} for e in sel]
        for t in trends(cells):
            extra = f" ({'; '.join(t['exceptions'])})" if t["exceptions"] else ""
            lines.append(f"  - {t['trend']}: **{'held' if t['held'] else 'did not hold'}** over {t['checked']} "
                         f"comparisons{extra}")
    return lines


@dataclass
class ProtocolPlan:
    """What scripts/paper_protocol.py was asked for."""

    sensors: Sequence[str] = SENSORS
    fixations: Sequence[float] = FIXATIONS
    pipelines: Sequence[str] = tuple(PIPELINES)
    pole_model: str = DEFAULT_POLE_MODEL
    datasets: int = DATASETS
    episodes: int = EPISODES
    workers: int = 1
    report_only: bool = False  # the report from what RUNS holds, whatever code made it, running nothing
    out: str = os.path.join(REPO_ROOT, "reports", "control")
    runs: str = os.path.join(REPO_ROOT, "runs", "paper_protocol")
    command: str = "python scripts/paper_protocol.py"


def order_table(order_rows: Sequence[dict]) -> str:
    """Markdown: per observation, stable designs at l0 = 1.0 of each p, and the p chosen."""
    sensors = list(dict.fromkeys(r["sensor"] for r in order_rows))
    ps = sorted({r["p"] for r in order_rows})
    lines = ["| observation | " + " | ".join(f"p = {p}" for p in ps) + " | chosen |",
             "|---|" + "---|" * (len(ps) + 1)]
    for s in sensors:
        rs = [r for r in order_rows if r["sensor"] == s]
        cells = []
        for p in ps:
            got = [r for r in rs if r["p"] == p]
            cells.append(f"{sum(r['stable'] for r in got)}/{len(got)}")
        lines.append(f"| {s} | " + " | ".join(cells) + f" | p = {choose_order(rs)} |")
    return "\n".join(lines)


def write_report(entries: Sequence[dict], plan: ProtocolPlan, wall_s: float, order_rows: Sequence[dict] = (),
                 graph_wall_s: float | None = None) -> str:
    """reports/control/paper_protocol.{json,md}; returns the JSON path. wall_s: the run's (NaN
    for a --report-only rewrite, which gives graph_wall_s, the graph runs' summed wall time)."""
    os.makedirs(plan.out, exist_ok=True)
    path = os.path.join(plan.out, "paper_protocol.json")
    orders = {s: choose_order([r for r in order_rows if r["sensor"] == s])
              for s in dict.fromkeys(r["sensor"] for r in order_rows)}
    with open(path, "w") as fh:
        json.dump({"command": plan.command, "pole_model": plan.pole_model, "episodes": plan.episodes,
                   "datasets": plan.datasets, "wall_s": None if wall_s != wall_s else round(wall_s, 1),
                   "graph_wall_s_sum": None if graph_wall_s is None else round(graph_wall_s, 1),
                   "pipelines": {k: PIPELINES[k].label for k in plan.pipelines}, "orders": orders,
                   "order_choice": [{k: v for k, v in r.items() if k != "key"} for r in order_rows],
                   "paper_protocol": list(entries)}, fh, indent=1)
    choice = ("\n## The ARX order of `orders`, chosen at l0 = 1.0\n\nDesigns at l0 = 1.0 stable with the true "
              f"linearization, of {plan.datasets} datasets, per order; the most often stable p is held for every "
              "l0 (ties: the smaller).\n\n" + order_table(order_rows) + "\n") if order_rows else ""
    with open(os.path.join(plan.out, "paper_protocol.md"), "w") as fh:
        fh.write("# Tab. 1's H-infinity column by the paper's protocol\n\n"
                 f"`{plan.command}` (cartpole_sim/experiments/paper_protocol.py). Per cell: {plan.datasets} random datasets "
                 f"of {SAMPLES:,} samples of the cell's own perceived z (fewer where the cell holds fewer), each "
                 "identified by the pipeline and closed by its H-infinity controller with Appendix E's epsilon "
                 "(true z 5e-3, both CNNs 1e-6) and nu = 1; 'stable' is internal stability with the true ZOH "
                 f"linearization; each controller ran {plan.episodes} episodes through the ROS graph (sweep "
                 "driver, lockstep, bags scored); the median is over the seven controllers' mean rewards (a "
                 "dataset with no controller scores 0), its se a bootstrap over them. 'paper H-inf' is the "
                 "paper's Tab. 1 median; 'ours, best shipped' is the committed sweep's H-infinity cell "
                 "(reports/sweep: another statistic, one controller, the best of our methods). "
                 + (f"Wall time {wall_s:.0f} s on this machine." if wall_s == wall_s else
                    f"Rewritten by --report-only from the stored runs (the graph runs took {graph_wall_s:.0f} s "
                    "of wall time summed over the controllers; a cell missing here has controllers not yet "
                    "run).") + "\n\n"
                 + "".join(f"- `{k}`: {PIPELINES[k].label}\n" for k in plan.pipelines) + "\n"
                 + protocol_table(entries) + "\n"
                 + ("\n## Targets (issue 31)\n\n" + "\n".join(target_lines(entries)) + "\n" if entries else "")
                 + choice)
    return path


SHIPPED_SWEEPS = (os.path.join(REPO_ROOT, "reports", "sweep", "results.json"),  # the point mass's Tab. 1
                  os.path.join(REPO_ROOT, "reports", "plants", "rod", "results.json"))  # the rod's


def shipped_sweep(paths=SHIPPED_SWEEPS) -> Callable[[str, float, str], dict | None]:
    """(sensor, l0, plant) -> the committed sweeps' H-infinity record (our best shipped
    controller of the cell), None where no sweep has one."""
    results = []
    for path in [paths] if isinstance(paths, str) else paths:
        try:
            with open(path) as fh:
                results += json.load(fh)
        except OSError:
            pass
    table = {(r["sensor"], float(r["fixation"]), r.get("pole_model", DEFAULT_POLE_MODEL)): r
             for r in results if r["controller"] == "hinf"}
    return lambda s, f, pm: table.get((s, float(f), pm))


def stored_rows(cache_path: str, plan: ProtocolPlan) -> tuple[list[dict], list[dict]]:
    """(design rows, order rows) of the plan's cells as RUNS/designs.jsonl holds them, whatever
    code made them (the newest row of each design): what --report-only reports, running nothing.
    The rows keep their keys, so a report names what it pooled."""
    designs: dict[tuple, dict] = {}
    orders: dict[tuple, dict] = {}
    with open(cache_path) as fh:
        for line in fh:
            try:
                r = json.loads(line)
            except ValueError:  # a line torn by a killed writer
                continue
            if "pipeline" in r and r.get("pole_model", DEFAULT_POLE_MODEL) == plan.pole_model:
                designs[(r["sensor"], r["fixation"], r["pipeline"], r["dataset"])] = r
            elif "p" in r and "pipeline" not in r:
                orders[(r["sensor"], r["p"], r["dataset"])] = r
    rows = [designs[(s, f, p, k)] for s in plan.sensors for f in plan.fixations for p in plan.pipelines
            for k in range(plan.datasets) if (s, f, p, k) in designs]
    order_rows = [orders[(s, p, k)] for s in plan.sensors for p in ORDER_GRID for k in range(plan.datasets)
                  if (s, p, k) in orders]
    return rows, order_rows


def run_protocol(plan: ProtocolPlan, progress=tqdm) -> list[dict]:
    """The designs (cached in RUNS/designs.jsonl, controller files in RUNS/controllers/), the
    graph runs (resumable: RUNS/sweep/cells.jsonl, bags in bags/paper_protocol/) and the report."""
    t0 = time.monotonic()
    params = CartpoleParams(pole_model=plan.pole_model)
    cells = [(s, f) for s in plan.sensors for f in plan.fixations]
    directory = os.path.join(plan.runs, "controllers")
    store = os.path.join(plan.runs, "sweep")
    if plan.report_only:
        rows, order_rows = stored_rows(os.path.join(plan.runs, "designs.jsonl"), plan)
        stored = sweep_store(store).load()
        records = [stored[c.key] for c in protocol_cells(rows, directory, plan.episodes) if c.key in stored]
        entries = protocol_entries(rows, records, shipped_sweep())
        write_report(entries, plan, float("nan"), order_rows, graph_wall_s=sum(r["wall_s"] for r in records))
        return entries
    require_cells(SYSID_ROOT, cells, plan.pole_model)
    cache = ResultCache(os.path.join(plan.runs, "designs.jsonl"))
    orders, order_rows = {}, []
    if any(PIPELINES[p].choose_order for p in plan.pipelines):
        require_cells(SYSID_ROOT, [(s, CHOICE_FIXATION) for s in plan.sensors], plan.pole_model)
        for s in progress(plan.sensors, desc=f"paper protocol: ARX order at l0 = {CHOICE_FIXATION}", unit="sensor"):
            cell = load_cell(SYSID_ROOT, s, CHOICE_FIXATION, plan.pole_model)
            rows_s = [order_row(cache, cell, s, p, k, params) for p in ORDER_GRID for k in range(plan.datasets)]
            orders[s] = choose_order(rows_s)
            order_rows += rows_s
    jobs = [(s, f, p, k) for s, f in cells for p in plan.pipelines for k in range(plan.datasets)]
    rows, data = [], {}
    for s, f, p, k in progress(jobs, desc="paper protocol: designs", unit="design"):
        if (s, f) not in data:
            data = {(s, f): load_cell(SYSID_ROOT, s, f, plan.pole_model)}  # one cell's data at a time
        rows.append(design_controller(cache, data[(s, f)], s, f, p, k, directory, params, orders.get(s)))
    graph_cells = protocol_cells(rows, directory, plan.episodes)
    bar = progress(total=len(graph_cells), desc="paper protocol: graph runs", unit="controller")
    records = run_sweep(graph_cells, store, SweepOptions(workers=plan.workers),
                        bag_root=os.path.join(REPO_ROOT, "bags", "paper_protocol"),
                        on_result=lambda rec: bar.update(1))
    bar.close()
    entries = protocol_entries(rows, records, shipped_sweep())
    write_report(entries, plan, time.monotonic() - t0, order_rows)
    return entries
