"""The noise study (beyond the paper): how much z error identification tolerates.

The true-z bags with white Gaussian noise of sigma [m] added to z, ARXHK and N4SID at
NOISE_SAMPLES samples on several datasets: how many of the resulting controllers are
internally stable with the true plant (noise.md). Each design is cached (result_cache) under
DESIGN_SOURCES and this module, and the cell's trajectories.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.sysid.cell_data import CellData
from cartpole_control.synthesis.design import design, identify
from cartpole_control.studies.design_rows import DESIGN_SOURCES
from cartpole_control.studies.ident_check import IO_METHODS
from cartpole_control.studies.result_cache import ResultCache, cache_key, source_digest
from cartpole_control.sysid.trajectories import Trajectory

NOISE_SIGMAS_M = (0.0, 0.0005, 0.001, 0.002, 0.005, 0.013)
NOISE_SAMPLES = 20000
NOISE_SOURCES = DESIGN_SOURCES + ("cartpole_control/studies/noise_study.py",)


def noisy(trajs: Sequence[Trajectory], sigma_m: float, seed: int) -> list[Trajectory]:
    """The trajectories with white noise of std sigma_m [m] added to z (one generator, seeded)."""
    rng = np.random.default_rng(seed)
    return [Trajectory(t.state, t.z + sigma_m * rng.standard_normal(len(t.z)), t.u) for t in trajs]


def noise_design(cache: ResultCache, cell: CellData, method: str, fixation_m: float, sigma_m: float,
                 dataset: int, epsilon: float, params: CartpoleParams = CartpoleParams()) -> dict:
    """One design (cached) on the true-z `cell` with noise of sigma_m [m] (seed 1000 + dataset)."""
    what = f"noise|{params.pole_model}|{method}|{fixation_m:.2f}|{sigma_m:g}|{dataset}|eps{epsilon:g}"
    key = cache_key(what, source_digest(NOISE_SOURCES), cell.digest)
    row = cache.get(key)
    if row is not None:
        return row
    model = identify(noisy(cell.trajs, sigma_m, 1000 + dataset), method, fixation_m,
                     min(NOISE_SAMPLES, cell.samples), dataset)
    row = {"key": key, "fixation": fixation_m, "pole_model": params.pole_model, "method": method,
           "sigma_m": sigma_m, "dataset": dataset}
    try:
        _, rec = design(model, epsilon, fixation_m, params)
        row.update({"stable_with_true": rec["stable_with_true"], "hinf_T": rec["hinf_T"], "gamma": rec["gamma"]})
    except RuntimeError as e:
        row.update({"stable_with_true": False, "hinf_T": None, "gamma": None, "error": str(e)})
    return cache.put(row)


def noise_table(rows: Sequence[dict], fixations: Sequence[float], sigmas: Sequence[float]) -> str:
    """Per (l0, method): stable designs / datasets at each sigma, with the median ||T||_inf."""
    lines = ["| l0 | method | " + " | ".join(f"{1000 * s:g} mm" for s in sigmas) + " |",
             "|---|---|" + "---|" * len(sigmas)]
    for f in fixations:
        for m in IO_METHODS:
            cells = []
            for s in sigmas:
                rs = [r for r in rows if r["fixation"] == f and r["method"] == m and r["sigma_m"] == s]
                if not rs:
                    cells.append("-")
                    continue
                ok = [r for r in rs if r["stable_with_true"]]
                t = f" (||T|| {np.median([r['hinf_T'] for r in ok]):.1f})" if ok else ""
                cells.append(f"{len(ok)}/{len(rs)}{t}")
            lines.append(f"| {f:.1f} | {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def noise_document(table: str, epsilon: float) -> str:
    """noise.md."""
    return ("Controllers internally stable with the true plant, of datasets identified from true z "
            f"plus white noise (median ||T||inf of the stable ones), {NOISE_SAMPLES:,} samples, "
            f"epsilon {epsilon:g}.\n\n" + table + "\n")
