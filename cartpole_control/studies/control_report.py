"""The control report (scripts/control_report.py): Tab. 2, Fig. 4 and the studies beside them.

Sections, each in its module: Tab. 2 (tab2), Fig. 4 (sample_complexity), the identification
check (ident_check), the noise study (noise_study), closed-loop noise (closed_loop_noise) and
the shipped controllers (shipped_table). ``run_report`` computes them for a ReportPlan and
writes OUT/tab2.md, shipped.md, ident.md, closed_loop_noise.md, noise.md,
fig4_sample_complexity.png and results.json.

Every needed cell's bags are checked before anything is computed or written: a report without
its data raises cell_data.MissingData naming the scripts/collect_sysid.py command, and the
committed reports stay as they are. A section with no rows is not written either. Designs and
closed-loop runs are cached (result_cache, keyed on code and input) in plan.cache, under
runs/ by default, so an interrupted report resumes.
"""
from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

from tqdm import tqdm

from cartpole_sim.cells import DEFAULT_POLE_MODEL, PLANT_SUFFIX
from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.sysid.cell_data import SYSID_ROOT, load_cell, require_cells
from cartpole_control.studies.closed_loop_noise import closed_loop_document, closed_loop_noise, closed_loop_table
from cartpole_control.synthesis.hinf import CONTROLLER_DIR
from cartpole_control.studies.ident_check import IO_METHODS, ident_document, ident_rows
from cartpole_control.studies.noise_study import NOISE_SIGMAS_M, noise_design, noise_document, noise_table
from cartpole_sim.result_store import REPO_ROOT, ResultStore
from cartpole_control.studies.result_cache import CACHE_DIR
from cartpole_control.studies.sample_complexity import BUDGETS, Fig4Grid, fig4_rows, plot_fig4
from cartpole_control.studies.shipped_table import shipped_document, shipped_rows
from cartpole_control.studies.tab2 import row_force_limit, tab2_document, tab2_rows
from cartpole_control.synthesis.weight_selection import WEIGHTS_FILE, chosen_weights


def default_out(pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """reports/control (point mass) or reports/control_rod (uniform rod)."""
    return os.path.join(REPO_ROOT, "reports", "control" + PLANT_SUFFIX[pole_model])


@dataclass
class ReportPlan:
    """What to compute. fig4_sensors None: the sensors; noise_sigmas empty: no noise study."""

    fixations: Sequence[float] = (1.0, 0.9, 0.8, 0.7)
    sensors: Sequence[str] = ("true",)
    budgets: Sequence[int] = BUDGETS
    datasets: int = 7
    iterations: int = 10
    bags_root: str = SYSID_ROOT
    out: str | None = None
    cache: str = os.path.join(CACHE_DIR, "cache.jsonl")
    skip_fig4: bool = False
    fig4_sensors: Sequence[str] | None = None
    fig4_methods: Sequence[str] = IO_METHODS
    noise_sigmas: Sequence[float] = NOISE_SIGMAS_M
    noise_datasets: int = 5
    noise_episodes: int = 20
    pole_model: str = DEFAULT_POLE_MODEL
    controllers: str = CONTROLLER_DIR
    weights: str = WEIGHTS_FILE
    params: CartpoleParams = field(init=False)

    def __post_init__(self) -> None:
        self.params = CartpoleParams(pole_model=self.pole_model)
        self.out = self.out or default_out(self.pole_model)
        self.fig4_sensors = list(self.fig4_sensors or self.sensors)

    def needed_cells(self) -> list[tuple[str, float]]:
        """(sensor, l0) of every cell whose bags the plan reads."""
        cells = [("true", f) for f in self.fixations]
        if not self.skip_fig4:
            cells += [(s, f) for s in self.fig4_sensors for f in self.fixations]
        return cells

    def design_count(self) -> int:
        """Designs the plan makes (a progress bar's total)."""
        n = 2 * len(self.fixations) * (len(self.sensors) + 1)  # Tab. 2: two force-limit protocols
        if not self.skip_fig4:
            n += len(self.fig4_sensors) * len(self.fixations) * len(self.budgets) * self.datasets * len(self.fig4_methods)
        return n + len(self.fixations) * len(IO_METHODS) * len(self.noise_sigmas) * self.noise_datasets


@dataclass
class ReportRows:
    """What run_report computed, before it is written."""

    designs: list[dict] = field(default_factory=list)
    closed: list[dict] = field(default_factory=list)
    noise: list[dict] = field(default_factory=list)
    ident: list[str] = field(default_factory=list)
    shipped: list[str] = field(default_factory=list)


def compute(plan: ReportPlan, cache: ResultStore) -> ReportRows:
    """Every section's rows (cached designs and runs reused)."""
    eps, nu = chosen_weights(plan.pole_model, plan.weights)
    p, out = plan.params, ReportRows()
    out.closed = [r for s in plan.sensors for f in plan.fixations
                  for r in closed_loop_noise(cache, f, plan.noise_sigmas, plan.noise_episodes, s, p, plan.controllers)]
    bar = tqdm(total=plan.design_count(), desc="designs", unit="design")
    for f in plan.fixations:
        true = load_cell(plan.bags_root, "true", f, plan.pole_model)
        out.designs += tab2_rows(cache, true, f, plan.sensors, eps, nu, plan.iterations, p)
        bar.update(2 * (len(plan.sensors) + 1))
        out.noise += [noise_design(cache, true, m, f, sigma, k, eps["true"], p) for m in IO_METHODS
                      for sigma in plan.noise_sigmas for k in range(plan.noise_datasets)]
        bar.update(len(IO_METHODS) * len(plan.noise_sigmas) * plan.noise_datasets)
        out.ident += ident_rows(true.trajs, f, p)
    for s in [] if plan.skip_fig4 else plan.fig4_sensors:
        for f in plan.fixations:
            grid = Fig4Grid(plan.budgets, plan.fig4_methods, plan.datasets, plan.iterations)
            out.designs += fig4_rows(cache, load_cell(plan.bags_root, s, f, plan.pole_model), f, s, grid, eps[s], nu[s],
                                     p, bar.update)
    bar.close()
    out.shipped = shipped_rows(plan.fixations, plan.pole_model, plan.controllers)
    return out


BOOKKEEPING = ("key", "legacy_key", "migrated", "pole_model")  # cache fields, not results (the plant: OUT's name)


def table_name(row: dict) -> str:
    """A design's table in results.json: 'fig4', 'tab2' (force clamped to the actuator's limit)
    or 'tab2_no_force_limit' (the paper's evaluation)."""
    if not row.get("tab2"):
        return "fig4"
    return "tab2_no_force_limit" if math.isinf(row_force_limit(row)) else "tab2"


def results_json(rows: ReportRows, eps: dict) -> dict:
    """results.json: one entry per (design, test sensor), and the two noise studies' rows."""
    out = [{"fixation": r["fixation"], "sensor": s, "method": r["method"], "samples": r["samples"],
            "dataset": r["dataset"], "gamma": r["gamma"], "hinf_T": r["hinf_T"], "bound": r["bound"],
            "max_angle_deg": ang, "table": table_name(r)}
           for r in rows.designs for s, ang in r["angles"].items()]
    return {"epsilon": eps, "rows": out,
            "closed_loop_noise": [{k: v for k, v in r.items() if k not in BOOKKEEPING} for r in rows.closed],
            "noise_study": [{k: v for k, v in r.items() if k not in BOOKKEEPING} for r in rows.noise]}


def weights_source(path: str) -> str:
    """How tab2.md names a weights file: relative to cartpole_control/ (controllers/epsilon.json)
    if it is in the package, else its absolute path."""
    package = os.path.dirname(os.path.dirname(os.path.abspath(WEIGHTS_FILE)))
    rel = os.path.relpath(os.path.abspath(path), package)
    return os.path.abspath(path) if rel.startswith(os.pardir) else rel


def write(plan: ReportPlan, rows: ReportRows) -> dict[str, str]:
    """Write every section that has rows; {file name: text} of the markdown written."""
    eps, _ = chosen_weights(plan.pole_model, plan.weights)
    docs = {"tab2.md": tab2_document(rows.designs, plan.fixations, weights_source=weights_source(plan.weights))
            if rows.designs else None,
            "shipped.md": shipped_document(rows.shipped) if rows.shipped else None,
            "ident.md": ident_document(rows.ident) if rows.ident else None,
            "closed_loop_noise.md": closed_loop_document(closed_loop_table(
                rows.closed, plan.fixations, plan.sensors, plan.noise_sigmas), plan.noise_episodes)
            if rows.closed else None,
            "noise.md": noise_document(noise_table(rows.noise, plan.fixations, plan.noise_sigmas), eps["true"])
            if rows.noise else None}
    os.makedirs(plan.out, exist_ok=True)
    written = {}
    for name, text in docs.items():
        if text is None:
            print(f"control_report: nothing for {name}; the existing file (if any) is kept", file=sys.stderr)
            continue
        with open(os.path.join(plan.out, name), "w") as fh:
            fh.write(text)
        written[name] = text
    if not plan.skip_fig4:
        plot_fig4(rows.designs, plan.fixations, plan.fig4_sensors, plan.fig4_methods,
                  os.path.join(plan.out, "fig4_sample_complexity.png"))
    with open(os.path.join(plan.out, "results.json"), "w") as fh:
        json.dump(results_json(rows, eps), fh, indent=1)
    return written


def run_report(plan: ReportPlan) -> list[dict]:
    """Check the data, compute, write; the results.json rows. cell_data.MissingData (nothing
    computed or written) if a needed cell was not recorded."""
    require_cells(plan.bags_root, plan.needed_cells(), plan.pole_model)
    rows = compute(plan, ResultStore(plan.cache))
    written = write(plan, rows)
    for name in ("tab2.md", "closed_loop_noise.md", "noise.md"):
        if name in written:
            print(written[name].split("\n\n", 1)[1], file=sys.stderr)
    return results_json(rows, chosen_weights(plan.pole_model, plan.weights)[0])["rows"]
