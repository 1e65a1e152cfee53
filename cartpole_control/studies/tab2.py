"""Tab. 2 of the paper from our bags: the maximum stabilized initial angle [deg] per fixation.

Columns: an H-infinity controller synthesized on a full-state least-squares model fit to
TAB2_TRAJECTORIES whole true-z trajectories, with each perception's weights (epsilon, nu),
tested with that perception (true z, depth CNN, RGB CNN); and one synthesized on an N4SID model
of 20,000 true-z samples, tested on true z. The paper's values are printed beside ours.

Two protocols, the same controllers: the force clamped to the actuator's limit
(CartpoleParams.force_limit_n, 10 N, as everywhere in the project) and not clamped at all
(NO_FORCE_LIMIT), as in the paper's evaluation. Its code (jingxixu/rl-vs-control) sends the
H-infinity controller's output to the env unclipped (enjoy_hinf_controller.py:
``env.step(action)``), and the env passes it to PyBullet as a joint force (cartpole_env.py:
``force = action``, TORQUE_CONTROL, which acts for the first of the period's 5 sub-steps only,
so the cart gets a fifth of the commanded impulse; an identified model absorbs that gain, and
without a clamp it changes nothing else). Its reward evaluation also replaces each trial's
first force by 0, which is not done here (its repository has no code for Tab. 2's bisection;
README, Tab. 2, measures what the zeroing does). With the rod plant (pole_model uniform_rod)
and the paper's weights (controllers/paper_weights.json), the unclamped table is Tab. 2 as the
paper ran it (reports/control_rod_paper). The 10 N clamp
binds early: not clamped, the true-z designs' first force on a 1 deg tilt is about 130 N, the
image designs' about 4 N.
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence

from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.paper import PAPER

from cartpole_control.sysid.cell_data import CellData
from cartpole_control.studies.design_rows import DesignSpec, design_row
from cartpole_sim.result_store import ResultStore

TAB2_TRAJECTORIES = 100
TAB2_N4SID_SAMPLES = 20000
TAB2_SENSORS = ("true", "depth", "rgb")
NO_FORCE_LIMIT = math.inf  # [N] the paper's evaluation: the H-infinity force is never clamped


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
    """The designs of one fixation's row, on the true-z `cell`: full-state per sensor, N4SID,
    each measured with the force clamped to params' limit and with it not clamped."""
    rows = []
    for limit in (params.force_limit_n, NO_FORCE_LIMIT):
        p = params.with_(force_limit_n=limit)
        rows += [design_row(cache, cell, DesignSpec("fullstate", fixation_m, None, 0, eps[s], (s,), "true", iterations,
                                                    trajectories=TAB2_TRAJECTORIES, nu=nu[s], params=p))
                 for s in sensors]
        rows.append(design_row(cache, cell, DesignSpec("n4sid", fixation_m, min(TAB2_N4SID_SAMPLES, cell.samples), 0,
                                                       eps["true"], ("true",), "true", iterations, params=p)))
    return [dict(r, tab2=True) for r in rows]


def row_force_limit(row: Mapping) -> float:
    """The force limit [N] of a row's angle trials (rows cached before it was recorded: 10 N)."""
    return row.get("force_limit_n", CartpoleParams.force_limit_n)


def tab2_markdown(rows: Sequence[dict], fixations: Sequence[float], paper: Mapping[float, list] | None = None,
                  force_limit_n: float = CartpoleParams.force_limit_n) -> str:
    """The table of the rows whose trials clamped the force to `force_limit_n` [N]: ours, the
    paper's in parentheses, and the Theorem 1 bound (ZOH)."""
    paper = paper_tab2() if paper is None else paper
    rows = [r for r in rows if r.get("tab2") and row_force_limit(r) == force_limit_n]
    lines = ["| l0 | full-state, true z | full-state, depth | full-state, RGB | N4SID, true z | bound (ZOH) |",
             "|---|---|---|---|---|---|"]
    for f in fixations:
        fs = [r for r in rows if r["method"] == "fullstate" and r["fixation"] == f]
        n4 = next((r for r in rows if r["method"] == "n4sid" and r["fixation"] == f), None)
        if not fs:
            continue
        angle = {s: r["angles"][s] for r in fs for s in r["angles"]}
        cells = [angle.get(s) for s in TAB2_SENSORS] + [n4["angles"]["true"] if n4 else None]
        fmt = [("-" if v is None else f"{v:.2f}") + ("" if pv is None else f" ({pv:.2f})")
               for v, pv in zip(cells, paper.get(f, [None] * 4))]
        lines.append(f"| {f:.1f} | " + " | ".join(fmt) + f" | {fs[0]['bound']:.3f} |")
    return "\n".join(lines)


def tab2_document(rows: Sequence[dict], fixations: Sequence[float], paper: Mapping[float, list] | None = None,
                  weights_source: str = "controllers/epsilon.json") -> str:
    """tab2.md: the table under each protocol, with what its columns are; `weights_source`: the
    file the designs' (epsilon, nu) came from (weight_selection.chosen_weights)."""
    limit = CartpoleParams.force_limit_n
    return ("Maximum stabilized initial angle [deg], ours (paper's in parentheses). Full-state columns: "
            f"one model fit to {TAB2_TRAJECTORIES} true-z trajectories, a controller synthesized with each "
            f"perception's (epsilon, nu) from {weights_source}, tested with that "
            "perception.\n\n"
            f"With the force clamped to the actuator's {limit:g} N (the project's plant):\n\n"
            + tab2_markdown(rows, fixations, paper, limit) + "\n\n"
            "With the force not clamped (the paper's evaluation: its code sends the controller's output to "
            "PyBullet unclipped; cartpole_control/studies/tab2.py), the same controllers:\n\n"
            + tab2_markdown(rows, fixations, paper, NO_FORCE_LIMIT) + "\n")
