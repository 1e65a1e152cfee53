"""Candidate ARXHK pipelines over the study's 12 cells: how many datasets give a stable loop.

Issue 31, item 3 (scripts/arxhk_candidates.py; reports/control/arxhk_candidates.md). Its target:
an ARXHK + H-infinity controller stable with the true ZOH linearization on at least 5 of 7
random 20,000-sample datasets in every cell (true z, depth CNN, RGB CNN; l0 = 1.0 .. 0.7).
Each candidate is an arxhk_study.Change (the fit's options, the stopping rule), synthesized
with the observation's shipped weights. Only identification, synthesis and the check run here
(a few seconds a design, no episodes): the table says which candidates are worth scoring in
the sim and through the graph. Rows are cached like the study's.
"""
from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from cartpole_sim.cells import FIXATIONS, SENSORS
from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.result_store import REPO_ROOT

from cartpole_control.studies.arxhk_study import Change, nearest, robustness, truncate, weights
from cartpole_control.sysid.cell_data import SYSID_ROOT, CellData, load_cell, require_cells
from cartpole_control.synthesis.design import design
from cartpole_control.studies.design_rows import DESIGN_SOURCES
from cartpole_control.synthesis.limits import discrete_plant, poles_and_zeros
from cartpole_control.studies.result_cache import CACHE_DIR, ResultCache, cache_key, source_digest
from cartpole_control.sysid import arxhk
from cartpole_control.sysid.trajectories import take_budget
from cartpole_control.synthesis.weight_selection import chosen_weights

CANDIDATE_SOURCES = DESIGN_SOURCES + ("cartpole_control/studies/arxhk_candidates.py", "cartpole_control/studies/arxhk_study.py")
SAMPLES = 20000
TARGET = 5  # of 7 datasets stable, in every cell

CANDIDATES: tuple[Change, ...] = (
    Change("shipped (okid, p = 10)"),
    Change("p = 20", {"p": 20}),
    Change("K = 50", {"markov": 50}),
    Change("stop at 10 deg", max_angle_deg=10.0),
    Change("p = 20, stop at 10 deg", {"p": 20}, max_angle_deg=10.0),
    Change("p = 40, stop at 10 deg", {"p": 40}, max_angle_deg=10.0),
    Change("appendix_b", {"variant": "appendix_b"}),
    Change("appendix_b, p = 20", {"variant": "appendix_b", "p": 20}),
    Change("integrators (p = 10)", {"variant": "integrators"}),
    Change("integrators, p = 20", {"variant": "integrators", "p": 20}),
    Change("integrators, stop at 5 deg", {"variant": "integrators"}, max_angle_deg=5.0),
    Change("okid, input lag 2", {"input_lag": 2}),
)


def candidate_row(cache: ResultCache, cell: CellData, sensor: str, fixation_m: float, change: Change,
                  dataset: int, shipped: tuple[dict, dict], params: CartpoleParams = CartpoleParams()) -> dict:
    """One (cell, candidate, dataset): stable with the true linearization, its radius, the
    identified unstable pole (cached)."""
    eps, nu = weights(change, sensor, shipped)
    what = f"arxhk_candidate|{params.pole_model}|{sensor}|{fixation_m:.2f}|{change!r}|{dataset}|eps{eps:g}|nu{nu:g}"
    key = cache_key(what, source_digest(CANDIDATE_SOURCES), cell.digest)
    row = cache.get(key)
    if row is not None:
        return row
    truth = discrete_plant(fixation_m, params, "zoh")
    pu = float(max(poles_and_zeros(fixation_m, params, "zoh")[0].real))
    data = truncate(cell.trajs, change.max_angle_deg) if change.max_angle_deg is not None else cell.trajs
    data = take_budget(data, min(SAMPLES, sum(t.samples for t in data)), np.random.default_rng(dataset))
    row = {"key": key, "sensor": sensor, "fixation": fixation_m, "pole_model": params.pole_model,
           "candidate": change.label, "dataset": dataset, "epsilon": eps, "noise_weight": nu,
           "samples": int(sum(t.samples for t in data))}
    try:
        model = arxhk.fit(data, **change.fit)
    except ValueError as e:  # trajectories too short for the ARX order
        return cache.put({**row, "stable": False, "rho_true": None, "pole": None, "error": str(e)})
    row["pole"] = nearest(model.poles(), pu).real
    try:
        d, rec = design(model, eps, fixation_m, params, noise_weight=nu)
    except RuntimeError as e:
        return cache.put({**row, "stable": False, "rho_true": None, "error": str(e)})
    return cache.put({**row, "stable": bool(rec["stable_with_true"]),
                      "rho_true": robustness(model, d.K, truth)["rho_true"], "hinf_T": rec["hinf_T"]})


def candidates_table(rows: Sequence[dict], candidates: Sequence[Change] = CANDIDATES) -> str:
    """Markdown: one line per candidate, one column per cell, 'stable/datasets (median radius)'."""
    cells = sorted({(r["sensor"], r["fixation"]) for r in rows}, key=lambda c: (SENSORS.index(c[0]), -c[1]))
    lines = ["| candidate | " + " | ".join(f"{s} {f:.1f}" for s, f in cells) + " | cells at target |",
             "|---|" + "---|" * (len(cells) + 1)]
    for c in candidates:
        entries, at_target = [], 0
        for s, f in cells:
            rs = [r for r in rows if r["candidate"] == c.label and (r["sensor"], r["fixation"]) == (s, f)]
            if not rs:
                entries.append("-")
                continue
            ok = sum(bool(r["stable"]) for r in rs)
            rho = [r["rho_true"] for r in rs if r.get("rho_true") is not None]
            at_target += ok >= TARGET * len(rs) / 7
            entries.append(f"{ok}/{len(rs)}" + (f" ({np.median(rho):.3f})" if rho else ""))
        lines.append(f"| {c.label} | " + " | ".join(entries) + f" | {at_target}/{len(cells)} |")
    return "\n".join(lines)


@dataclass
class CandidatesPlan:
    """What scripts/arxhk_candidates.py was asked for."""

    sensors: Sequence[str] = SENSORS
    fixations: Sequence[float] = FIXATIONS
    datasets: int = 7
    candidates: Sequence[Change] = CANDIDATES
    bags_root: str = SYSID_ROOT
    out: str = os.path.join(REPO_ROOT, "reports", "control")
    cache: str = os.path.join(CACHE_DIR, "arxhk_candidates.jsonl")
    command: str = "python scripts/arxhk_candidates.py"


READING_FILE = "arxhk_candidates_reading.md"  # beside the report: written from its table, kept across runs


def candidates_document(rows: Sequence[dict], plan: CandidatesPlan) -> str:
    """arxhk_candidates.md: what was measured, the table, and the reading kept in READING_FILE."""
    reading = os.path.join(plan.out, READING_FILE)
    body = ""
    if os.path.exists(reading):
        with open(reading) as fh:
            body = f"\n## Reading\n\n{fh.read().strip()}\n"
    return ("# ARXHK candidates over the cells\n\n"
            f"`{plan.command}`. Per candidate and cell: of {plan.datasets} random datasets of "
            f"{SAMPLES:,} samples (seeds 0..{plan.datasets - 1}; fewer where a stopping rule leaves fewer), "
            "how many give an H-infinity controller (the observation's shipped weights) internally "
            "stable with the true ZOH linearization, with the median spectral radius of that loop. "
            f"Target (issue 31): at least {TARGET} of 7 in every cell. No episodes are run here "
            "(cartpole_control/studies/arxhk_candidates.py).\n\n" + candidates_table(rows, plan.candidates) + "\n" + body)


def run_candidates(plan: CandidatesPlan, progress=tqdm) -> list[dict]:
    """Every (cell, candidate, dataset) row (cached), then arxhk_candidates.{md,json} in plan.out."""
    cells = [(s, f) for s in plan.sensors for f in plan.fixations]
    require_cells(plan.bags_root, cells)
    shipped, cache, rows = chosen_weights(), ResultCache(plan.cache), []
    jobs = [(s, f, c, k) for s, f in cells for c in plan.candidates for k in range(plan.datasets)]
    for s, f, c, k in progress(jobs, desc="arxhk candidates", unit="design"):
        rows.append(candidate_row(cache, load_cell(plan.bags_root, s, f), s, f, c, k, shipped))
    os.makedirs(plan.out, exist_ok=True)
    with open(os.path.join(plan.out, "arxhk_candidates.md"), "w") as fh:
        fh.write(candidates_document(rows, plan))
    with open(os.path.join(plan.out, "arxhk_candidates.json"), "w") as fh:
        json.dump({"command": plan.command, "rows": [{k: v for k, v in r.items() if k != "key"} for r in rows]},
                  fh, indent=1)
    return rows
