"""Tab. 2 of the paper from our bags: the maximum stabilized initial angle [deg] per fixation.

Columns: an H-infinity controller synthesized on a full-state least-squares model fit to
TAB2_TRAJECTORIES whole true-z trajectories, with each perception's weights (epsilon, nu),
tested with that perception (true z, depth CNN, RGB CNN); and one synthesized on an N4SID model
of 20,000 true-z samples, tested on true z. The paper's values are printed beside ours.
"""
from __future__ import annotations

import json
from collections.abc import Mapping, Sequence

from cartpole_sim.model import CartpoleParams
from cartpole_sim.paper import PAPER

from .cell_data import CellData
from .design_rows import design_row
from cartpole_sim.result_store import ResultStore

TAB2_TRAJECTORIES = 100
TAB2_N4SID_SAMPLES = 20000
TAB2_SENSORS = ("true", "depth", "rgb")


def paper_tab2(path: str = PAPER) -> dict[float, list[float]]:
    """The paper's rows {l0: [full-state true z, depth, RGB, N4SID true z]} ({} if absent)."""
    try:
        with open(path) as f:
            rows = json.load(f)["tab2_max_stabilized_angle_deg"]["rows"]
        return {r[0]: r[1:] for r in rows}
    except (OSError, KeyError, ValueError):
        return {}


def tab2_rows(cache: ResultStore, cell: CellData, fixation_m: float, sensors: Sequence[str],
              eps: Mapping[str, float], nu: Mapping[str, float], iterations: int = 10,
              params: CartpoleParams = CartpoleParams()) -> list[dict]:
    """The designs of one fixation's row, on the true-z `cell`: full-state per sensor, N4SID."""
    rows = [design_row(cache, cell, "fullstate", fixation_m, None, 0, eps[s], [s], "true", iterations,
                       trajectories=TAB2_TRAJECTORIES, nu=nu[s], params=params) for s in sensors]
    rows.append(design_row(cache, cell, "n4sid", fixation_m, min(TAB2_N4SID_SAMPLES, cell.samples), 0,
                           eps["true"], ["true"], "true", iterations, params=params))
    return [dict(r, tab2=True) for r in rows]


def tab2_markdown(rows: Sequence[dict], fixations: Sequence[float], paper: Mapping[float, list] | None = None) -> str:
    """The table: ours, the paper's in parentheses, and the Theorem 1 bound (ZOH)."""
    paper = paper_tab2() if paper is None else paper
    lines = ["| l0 | full-state, true z | full-state, depth | full-state, RGB | N4SID, true z | bound (ZOH) |",
             "|---|---|---|---|---|---|"]
    for f in fixations:
        fs = [r for r in rows if r.get("tab2") and r["method"] == "fullstate" and r["fixation"] == f]
        n4 = next((r for r in rows if r.get("tab2") and r["method"] == "n4sid" and r["fixation"] == f), None)
        if not fs:
            continue
        angle = {s: r["angles"][s] for r in fs for s in r["angles"]}
        cells = [angle.get(s) for s in TAB2_SENSORS] + [n4["angles"]["true"] if n4 else None]
        fmt = [("-" if v is None else f"{v:.2f}") + ("" if pv is None else f" ({pv:.2f})")
               for v, pv in zip(cells, paper.get(f, [None] * 4))]
        lines.append(f"| {f:.1f} | " + " | ".join(fmt) + f" | {fs[0]['bound']:.3f} |")
    return "\n".join(lines)


def tab2_document(table: str) -> str:
    """tab2.md: the table with what its columns are."""
    return ("Maximum stabilized initial angle [deg], ours (paper's in parentheses). Full-state columns: "
            f"one model fit to {TAB2_TRAJECTORIES} true-z trajectories, a controller synthesized with each "
            "perception's (epsilon, nu) from controllers/epsilon.json, tested with that perception.\n\n"
            + table + "\n")
