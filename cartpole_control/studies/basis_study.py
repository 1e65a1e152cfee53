"""Why Tab. 2's full-state column is low: the paper's H-infinity weights depend on the state basis.

Appendix C's generalized plant (hinf_synthesis.generalized_plant) puts a unit disturbance on
every state coordinate (w_x) and regulates every coordinate alike (r = [x; eps u]). A change of
state basis x = S x' leaves the plant's force-to-z map unchanged but not those weights, so the
controller synthesized depends on the basis the model is written in. The identified models come
in different bases: the full-state least-squares model (sysid/fullstate.py) in the physical one,
(h [m], h' [m/s], theta [rad], theta' [rad/s]); N4SID and ARXHK in whatever basis their
factorizations give.

This study removes identification from the question: it takes the exact ZOH linearization of
the plant (limits.discrete_plant), writes it in the physical basis and in python-control's
modal, observable and reachable canonical forms (the same transfer function, checked), designs
with one (eps, nu) in each, and measures each controller's maximum stabilized initial angle on
true z in the sim (design.max_angle, the bisection of Tab. 2). Rows: ``basis_rows``; table:
``basis_markdown``; script: scripts/basis_study.py.
"""
from __future__ import annotations

from collections.abc import Sequence

import control
import numpy as np

from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.synthesis.design import design, max_angle
from cartpole_control.synthesis.limits import discrete_plant
from cartpole_control.sysid.linear_model import LinearModel

BASES = ("physical", "modal", "observable", "reachable")


def plant_in_basis(fixation_m: float, basis: str, params: CartpoleParams = CartpoleParams()) -> LinearModel:
    """The exact ZOH force-to-z model of `params` at l0 = `fixation_m` [m] in `basis`: "physical"
    (the state (h, h', theta, theta')) or a python-control canonical form."""
    if basis not in BASES:
        raise ValueError(f"basis must be one of {BASES}, got {basis!r}")
    sys = discrete_plant(fixation_m, params, "zoh")
    if basis != "physical":
        sys = control.canonical_form(sys, basis)[0]
    return LinearModel(np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C), params.control_period_s,
                       f"exact_{basis}", {"fixation_m": float(fixation_m), "basis": basis})


def basis_rows(fixations: Sequence[float], weights: dict[str, tuple[float, float]],
               bases: Sequence[str] = BASES, iterations: int = 10,
               params: CartpoleParams = CartpoleParams()) -> list[dict]:
    """One row per fixation, weight set and basis: {fixation, weights, epsilon, nu, basis, gamma,
    hinf_T (the true plant's ||T||inf), stable_with_true, angle_deg (true z; 0 if unstable or
    if no controller exists, gamma and hinf_T then None)}.
    `weights` names each (eps, nu), e.g. {"true z": (0.01, 1.0)}."""
    rows = []
    for f in fixations:
        for name, (eps, nu) in weights.items():
            for basis in bases:
                try:
                    d, rec = design(plant_in_basis(f, basis, params), eps, f, params, noise_weight=nu)
                except RuntimeError:  # no controller for these weights in this basis
                    d, rec = None, {"gamma": None, "hinf_T": None, "stable_with_true": False}
                angle = max_angle(d.K, f, "true", iterations, params=params) if rec["stable_with_true"] else 0.0
                rows.append({"fixation": float(f), "weights": name, "epsilon": float(eps), "nu": float(nu),
                             "basis": basis, "gamma": rec["gamma"], "hinf_T": rec["hinf_T"],
                             "stable_with_true": rec["stable_with_true"], "angle_deg": float(angle)})
    return rows


def tab2_angles(control_results: dict) -> dict[str, dict[float, float]]:
    """From the control report's results.json: Tab. 2's true-z angles [deg] per fixation of the
    identified full-state model and of the N4SID model ({} where absent)."""
    out: dict[str, dict[float, float]] = {}
    for r in control_results.get("rows", []):
        if r.get("table") == "tab2" and r.get("sensor") == "true" and r.get("method") in ("fullstate", "n4sid"):
            name = "identified full-state model" if r["method"] == "fullstate" else "N4SID model"
            out.setdefault(name, {})[float(r["fixation"])] = float(r["max_angle_deg"])
    return out


def angle_text(row: dict) -> str:
    """A row's angle [deg] with two decimals, or why there is none: 'no controller' (SB10DD
    found none for these weights) or 'unstable' (with the true plant)."""
    if row.get("gamma") is None and "gamma" in row:
        return "no controller"
    return f"{row['angle_deg']:.2f}" if row.get("stable_with_true", True) else "unstable"


def basis_markdown(rows: Sequence[dict], references: dict[str, dict[float, float]] | None = None,
                   reference_weights: str = "true z") -> str:
    """Max stabilized angle [deg] on true z per fixation and weight set (rows) and basis
    (columns); `references` (column name -> {l0: angle}, e.g. ``tab2_angles``) fill extra
    columns on the rows of `reference_weights`, the weights Tab. 2's true-z designs used."""
    references = references or {}
    bases = list(dict.fromkeys(r["basis"] for r in rows))
    names = list(references)
    lines = ["| l0 | weights (eps, nu) | " + " | ".join([f"exact, {b}" for b in bases] + names) + " |",
             "|" + "---|" * (2 + len(bases) + len(names))]
    for f, w in dict.fromkeys((r["fixation"], r["weights"]) for r in rows):
        cell = {r["basis"]: r for r in rows if r["fixation"] == f and r["weights"] == w}
        first = next(iter(cell.values()))
        vals = [angle_text(cell[b]) if b in cell else "-" for b in bases]
        vals += [f"{references[n][f]:.2f}" if w == reference_weights and f in references[n] else "-" for n in names]
        lines.append(f"| {f:.1f} | {w} ({first['epsilon']:g}, {first['nu']:g}) | " + " | ".join(vals) + " |")
    return "\n".join(lines)


def basis_document(rows: Sequence[dict], references: dict[str, dict[float, float]], command: str) -> str:
    """basis.md: what the study is, the table, and the command that wrote it."""
    return ("Maximum stabilized initial angle [deg] on true z of H-infinity controllers synthesized on the "
            "exact ZOH linearization written in four state bases (same transfer function), with Appendix C's "
            "weights (cartpole_control/studies/basis_study.py). The last columns are Tab. 2's true-z designs on "
            f"identified models (reports/control/tab2.md).\n\nCommand: `{command}`\n\n"
            + basis_markdown(rows, references) + "\n")
