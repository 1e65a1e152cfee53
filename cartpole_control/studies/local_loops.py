"""The limit for learned controllers, measured: each shipped SAC policy's local loop beside the
shipped H-infinity controller's, against the Theorem 1 bound (issue 34, items 1 and 2).

Per cell (sensor, l0, plant) with a shipped policy: the SAC policy's linearization at the
upright equilibrium (sac/linearization.py) and the cell's best shipped H-infinity controller
are each closed with the sim's own ZOH linearization (synthesis/limits.discrete_plant, the one
the bound uses), and loop_figures gives stability, ||T||_inf, ||S||_inf and the margins. The
perception map is taken as the identity near the equilibrium (a CNN's estimate moves one for
one with z there; its error is noise, which the norms already weigh), so an image cell's loop
differs from the true-z one only by its controller.

A locally unstable loop is characterized by its closed-loop eigenvalues outside the unit
circle: their number, the largest |lambda| and its e-folding time 1 / ln|lambda| [steps]. An
e-folding time of a few hundred steps is a mode that a 500-step episode does not have time to
show; ``long_horizon`` therefore runs the policy in-process on true z for episodes of
LONG_STEPS steps (the paper's rules otherwise) and reports how long it survives, and runs its
own linearization (saturated at the force limit) as a controller of its own.
"""
from __future__ import annotations

import math
import os

import control
import numpy as np

from cartpole_sim.cells import FIXATIONS, PLANT_LABEL, SENSORS
from cartpole_sim.plant.episode import EpisodeRules, score
from cartpole_sim.plant.model import POLE_MODELS, CartpoleParams
from cartpole_sim.plant.simulation import Simulation

from cartpole_perception.estimator import FixationEstimator

from cartpole_control.evaluation.rollout import run_episode
from cartpole_control.sac.linearization import local_controller
from cartpole_control.sac.policy import SacController, policy_path
from cartpole_control.synthesis.hinf import HinfController, best_controller_path, save_controller
from cartpole_control.synthesis.hinf_synthesis import closed_loop, hinf_norm, is_stable
from cartpole_control.synthesis.limits import discrete_plant, poles_and_zeros, theorem1_bound
from cartpole_control.synthesis.loop_figures import loop_figures
from cartpole_control.sysid.closed_loop import FIR_TAPS, fir_hinf, markov_parameters

LONG_STEPS = 3000  # episode length of the long-horizon check [steps] (60 s; the paper's: 500)


def shipped_cells() -> list[tuple[str, float, str]]:
    """(sensor, l0, pole model) of every cell with a shipped (default-recipe) SAC policy."""
    return [(s, f, pm) for pm in POLE_MODELS for s in SENSORS for f in FIXATIONS
            if os.path.exists(policy_path(s, f, pm))]


def unstable_modes(plant, K) -> dict:
    """The closed loop's eigenvalues outside the unit circle: how many, the largest |lambda|,
    and its e-folding time [steps] (inf when stable; loop_rows writes it as None)."""
    eig = np.abs(np.linalg.eigvals(np.asarray(closed_loop(plant, K).A, float)))
    worst = float(eig.max())
    return {"unstable_modes": int((eig >= 1.0).sum()), "largest_eig": worst,
            "e_fold_steps": 1.0 / math.log(worst) if worst > 1.0 else math.inf}


class LinearizedSac(HinfController):
    """A SAC policy's local linearization run as a controller of its own (saturated at the
    force limit, like every controller here)."""

    @classmethod
    def of(cls, ctrl: SacController, dt: float) -> "LinearizedSac":
        K = local_controller(ctrl, dt).state_space()
        return cls(K.A, K.B, K.C, K.D, ctrl.limit)


def sac_local_loop(sensor: str, l0: float, pole_model: str = "point_mass", recipe: str = "shipped") -> dict:
    """The Tab. 1 figures of a SAC cell's local loop: bound, stable and t_inf (None when the
    loop is unstable), for the policy of `recipe` (sac.policy.policy_path)."""
    params = CartpoleParams(pole_model=pole_model)
    plant = discrete_plant(l0, params, "zoh")
    lin = local_controller(SacController.load(policy_path(sensor, l0, pole_model, recipe)), params.control_period_s)
    T = closed_loop(plant, lin.state_space())
    stable = is_stable(T)
    return {"bound": theorem1_bound(*poles_and_zeros(l0, params, "zoh")), "stable": stable,
            "t_inf": hinf_norm(T) if stable else None}


def save_linearized(sensor: str, l0: float, pole_model: str, path: str) -> str:
    """Write the shipped SAC policy's linearization as a controller file the H-infinity node runs
    (hinf_node's controller_path: the graph runs it as a controller of its own); returns path."""
    params = CartpoleParams(pole_model=pole_model)
    policy = policy_path(sensor, l0, pole_model)
    lin = local_controller(SacController.load(policy), params.control_period_s)
    save_controller(path, lin.state_space(), {"kind": "sac_linearized", "policy": os.path.basename(policy),
                                              "pole_model": pole_model, "sensor": sensor, "fixation": l0,
                                              "u0_n": lin.u0})
    return path


def fir_view(plant: control.StateSpace, K: control.StateSpace, taps: int = FIR_TAPS) -> float | None:
    """||T||inf of the first `taps` Markov parameters of the linear loop's T: what the data
    check's FIR of that length can at best report (None where the loop is unstable). Below
    ||T||inf where a closed-loop mode has not decayed within `taps` steps."""
    T = closed_loop(plant, K)
    if not is_stable(T):
        return None
    return fir_hinf(markov_parameters(T.A, T.B, T.C, T.D, taps))


def loop_rows(cells=None) -> list[dict]:
    """One row per (cell, controller in sac, hinf): limits.json's "cells" entries (without the
    data-identified norm) plus u0_n (SAC's action at the equilibrium) and unstable_modes."""
    rows = []
    for sensor, l0, pm in cells or shipped_cells():
        params = CartpoleParams(pole_model=pm)
        plant = discrete_plant(l0, params, "zoh")
        bound = theorem1_bound(*poles_and_zeros(l0, params, "zoh"))
        base = {"sensor": sensor, "l0": l0, "plant": pm, "bound": bound, "t_inf_from_data": None}
        lin = local_controller(SacController.load(policy_path(sensor, l0, pm)), params.control_period_s)
        K = lin.state_space()
        rows.append({**base, "controller": "sac", **_finite({**loop_figures(plant, K), **unstable_modes(plant, K)}),
                     "t_inf_fir": fir_view(plant, K), "u0_n": lin.u0, "controller_states": int(K.nstates)})
        path = best_controller_path(sensor, l0, pole_model=pm)
        if os.path.exists(path):
            h = HinfController.from_file(path)
            Kh = control.ss(h.A, h.B, h.C, h.D, params.control_period_s)
            rows.append({**base, "controller": "hinf", "hinf_file": os.path.basename(path),
                         **_finite({**loop_figures(plant, Kh), **unstable_modes(plant, Kh)}),
                         "t_inf_fir": fir_view(plant, Kh), "u0_n": 0.0,
                         "controller_states": int(Kh.nstates)})
    return rows


def _finite(fig: dict) -> dict:
    """JSON-safe: inf and nan as None."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in fig.items()}


def long_horizon(fixations=FIXATIONS, episodes: int = 20, steps: int = LONG_STEPS, seed: int = 0,
                 progress=None) -> list[dict]:
    """Per true-z point-mass cell: the shipped SAC policy, its linearization and the best shipped
    H-infinity controller, in-process, for `episodes` episodes of up to `steps` steps from the
    paper's initial states (seed `seed`, the same for each controller): mean steps survived and
    the share that reached 500 and `steps`. progress(): called after each controller."""
    out = []
    for l0 in fixations:
        sac = SacController.load(policy_path("true", l0))
        hinf = HinfController.from_file(best_controller_path("true", l0))
        for name, ctrl in (("sac", sac), ("sac_linearized", LinearizedSac.of(sac, 0.02)), ("hinf", hinf)):
            sim = Simulation(fixation_m=l0, rules=EpisodeRules(max_steps=steps), seed=seed)
            est = FixationEstimator("true", l0)
            survived = [run_episode(sim, ctrl, est) for _ in range(episodes)]
            s = score(survived, steps)
            out.append({"sensor": "true", "l0": l0, "plant": "point_mass", "controller": name, "steps": steps,
                        "episodes": episodes, "mean_steps": s["mean_reward"],
                        "reached_500": float(np.mean([n >= 500 for n in survived])),
                        "reached_all": s["success_rate"], "survived": survived})
            if progress:
                progress()
    return out


def report_lines(rows: list[dict], long: list[dict]) -> list[str]:
    """limits.md's tables."""
    def num(x, fmt="{:.2f}"):
        return "unstable" if x is None else fmt.format(x)

    lines = ["| plant | sensor | l0 | controller | bound | stable | ‖T‖∞ | ‖T‖∞ of its first "
             f"{FIR_TAPS} taps | ‖T‖∞ from data | ‖S‖∞ | gain margin down / up [dB] | "
             "phase margin [deg] | delay margin [periods] | unstable modes, largest abs(eig), e-fold [steps] | u0 [N] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        modes = (f"{r['unstable_modes']}, {r['largest_eig']:.4f}, {r['e_fold_steps']:.0f}"
                 if r["unstable_modes"] else "0")
        lines.append(f"| {PLANT_LABEL[r['plant']]} | {r['sensor']} | {r['l0']:.1f} | {r['controller']} | "
                     f"{r['bound']:.2f} | {'yes' if r['stable'] else 'no'} | {num(r['t_inf'])} | "
                     f"{num(r.get('t_inf_fir'))} | "
                     f"{'-' if r.get('t_inf_from_data') is None else format(r['t_inf_from_data'], '.2f')} | {num(r['s_inf'])} | "
                     f"{r['gain_down_db']:.1f} / {r['gain_up_db']:.1f} | {num(r['phase_margin_deg'], '{:.1f}')} | "
                     f"{r['delay_margin_periods'] if r['delay_margin_periods'] >= 0 else '-'} | {modes} | "
                     f"{r['u0_n']:.2f} |")
    if long:
        lines += ["", f"Long horizon (in-process, true z, point mass, episodes of up to {long[0]['steps']} steps "
                  "from the paper's initial states, seed 0):", "",
                  "| l0 | controller | episodes | mean steps survived | reached 500 | reached the end |",
                  "|---|---|---|---|---|---|"]
        for r in long:
            lines.append(f"| {r['l0']:.1f} | {r['controller']} | {r['episodes']} | {r['mean_steps']:.0f} | "
                         f"{r['reached_500']:.2f} | {r['reached_all']:.2f} |")
    return lines


def with_delay(out_dir: str, delay: list[dict]) -> None:
    """Rewrite out_dir's limits report from its own limits.json with the delay study's entries
    (studies/delay_study.py: limits.json's "delay" list and limits.md's delay section)."""
    import json

    with open(os.path.join(out_dir, "limits.json")) as f:
        saved = json.load(f)
    write_report(saved["cells"], saved["long_horizon"], out_dir, saved["command"], saved.get("graph", []), delay)


def delay_lines(delay: list[dict]) -> list[str]:
    lines = ["", "## Delay as a second limit", "",
             "The pipeline d periods late (the force at frame k answers frame k - d); bound: the sampled bound "
             "|p|^(1 + d) x Theorem 1 (synthesis/limits.py). 'retrained': the SAC policy trained with the delay "
             "(train_sac.py --delay), the H-infinity controller synthesized with the delay in its model. The "
             "whole study, with the loop figures, the graph check and the figure: [delay.md](delay.md).", "",
             "| sensor | l0 | d | bound | controller | retrained | mean reward | success |",
             "|---|---|---|---|---|---|---|---|"]
    for r in delay:
        lines.append(f"| {r['sensor']} | {r['l0']:.1f} | {r['delay']} | {r['bound']:.2f} | {r['controller']} | "
                     f"{'yes' if r['retrained'] else 'no'} | {r['mean_reward']:.1f} | {r['success_rate']:.2f} |")
    return lines


def write_report(rows: list[dict], long: list[dict], out_dir: str, command: str, graph: list[dict] = (),
                 delay: list[dict] | None = None) -> None:
    """limits.json ({"cells": rows, "long_horizon": long, "graph": graph, "delay": delay}), limits.md
    and limits.png (||T||_inf of each controller against the bound across l0, per plant and sensor)
    in out_dir. graph: rows of the linearized policies run through the ROS graph (l0,
    controller, episodes, mean_reward, success_rate, shipped_sac_mean_reward). delay: the delay
    study's entries (sensor, l0, controller, delay, retrained, mean_reward, success_rate, bound);
    None keeps those of the limits.json already there."""
    import json

    old = os.path.join(out_dir, "limits.json")
    if delay is None and os.path.exists(old):
        with open(old) as f:
            delay = json.load(f).get("delay", [])
    delay = list(delay or [])

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "limits.json"), "w") as f:
        json.dump({"command": command, "cells": rows, "long_horizon": long, "graph": list(graph), "delay": delay},
                  f, indent=1)
    groups = sorted({(r["plant"], r["sensor"]) for r in rows})
    fig, axes = plt.subplots(1, len(groups), figsize=(3.2 * len(groups), 3.2), squeeze=False, sharey=True)
    for ax, (pm, sensor) in zip(axes[0], groups):
        sel = sorted((r for r in rows if (r["plant"], r["sensor"]) == (pm, sensor)), key=lambda r: r["l0"])
        l0s = sorted({r["l0"] for r in sel})
        ax.plot(l0s, [next(r["bound"] for r in sel if r["l0"] == x) for x in l0s], "k--", label="Theorem 1 bound")
        for ctrl, marker in (("hinf", "o"), ("sac", "s")):
            pts = [(r["l0"], r["t_inf"]) for r in sel if r["controller"] == ctrl]
            ok = [(x, y) for x, y in pts if y is not None]
            if ok:
                ax.plot(*zip(*ok), marker + "-", label=f"{ctrl} ||T||inf")
            bad = [x for x, y in pts if y is None]
            if bad:
                ax.plot(bad, [1.0] * len(bad), marker, mfc="none", color="red", label=f"{ctrl}: unstable loop")
        ax.set_yscale("log")
        ax.set_xlabel("l0 [m]")
        ax.set_title(f"{PLANT_LABEL[pm]}, {sensor}", fontsize=9)
        ax.invert_xaxis()
    axes[0][0].set_ylabel("||T||inf (local loop)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "limits.png"), dpi=110)
    sac = [r for r in rows if r["controller"] == "sac"]
    stable_sac = sum(r["stable"] for r in sac)
    below = [r for r in rows if r["stable"] and r["t_inf"] is not None and r["t_inf"] < r["bound"]]
    lines = ["# The limit for learned controllers: SAC's local loop against the bound", "",
             f"`{command}` (cartpole_control/studies/local_loops.py). Each shipped SAC policy is linearized at the "
             "upright equilibrium by autograd (an FIR controller in z with feedback through its past forces, "
             "sac/linearization.py) and closed, like the cell's best shipped H-infinity controller, with the sim's "
             "ZOH linearization (the plant of the Theorem 1 bound); the CNN is the identity near the "
             "equilibrium. Figure: limits.png.", "",
             f"SAC local loops stable: **{stable_sac} of {len(sac)}**. Stable loops with ||T||inf below the bound: "
             f"{len(below)} (the bound holds for every linear controller; one below it would be a bug).", "",
             "‖T‖∞ from data: the same loop identified from a bag of the cell's controller run through the ROS graph "
             "with a probe of U[-0.5, 0.5] N added to every force (a 200-tap FIR from the probe to u - r, "
             "cartpole_sim/experiments/local_loops_graph.py), for every stable loop (on RGB and depth the identified T includes the CNN's error, "
             "which the linearized loop takes as the identity); '-': not measured. "
             f"‖T‖∞ of its first {FIR_TAPS} taps: the linearized loop's own impulse response cut to the FIR's "
             "length, what the data check can at best report of it; below ‖T‖∞ where a closed-loop mode has "
             "not decayed within the FIR (the rod's lightly damped H-infinity loops). A figure from data well above "
             "it (SAC's) is the loop in operation differing from its linearization.", ""]
    lines += report_lines(rows, long)
    if graph:
        lines += ["", "Through the ROS graph (the sweep driver; each linearized policy run by the H-infinity node "
                  "as a controller file, seed 0, true z, point mass):", "",
                  "| l0 | controller | episodes | mean reward | success |", "|---|---|---|---|---|"]
        for r in graph:
            lines.append(f"| {r['l0']:.1f} | {r['controller']} | {r['episodes']} | {r['mean_reward']:.1f} | "
                         f"{r['success_rate']:.2f} |")
    if delay:
        lines += delay_lines(delay)
    lines.append("")
    with open(os.path.join(out_dir, "limits.md"), "w") as f:
        f.write("\n".join(lines))
