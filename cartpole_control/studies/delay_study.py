"""Delay as a second limit, measured (issue 34, item 3).

For a pipeline that answers d whole periods late (evaluation/delay.py: the force at frame k
answers frame k - d), per cell and d in DELAYS:

- the bound: synthesis/limits.sampled_bound, |p|^(r0 + d) times the paper's Theorem 1 figure
  (r0 = 1, the ZOH plant's relative degree), beside Theorem 1 itself and what H-infinity
  synthesis reaches on the delayed linearization (limits.achievable_T, a numerical check from
  above);
- three controllers in the delayed loop, each closed with the delayed true linearization
  (stable? ||T||_inf) and run in-process from rest-like initial states by the paper's episode
  rules (mean reward, success rate): the shipped SAC policy (trained without delay), the cell's
  best shipped H-infinity controller (synthesized without delay), and an H-infinity controller
  synthesized on the same identified model with the delay in it (LinearModel.with_input_delay,
  the shipped record's nu and weights on the plant's states, none on the register of past
  forces), its epsilon chosen per d from EPSILONS by the in-process score on
  the scoring episodes (design.EVAL_SEED, not the study's): what a designer who knows the
  latency does.

The in-process loop is the graph's (same Simulation, perception and DelayedController the
controller node wraps its controller in); scripts/delay_study.py runs a few cells through the
ROS graph with the node's ``delay`` parameter as a check.
"""
from __future__ import annotations

import json
import os

import control
import numpy as np
from scipy.stats import spearmanr

from cartpole_sim.plant.model import CartpoleParams
from cartpole_sim.plant.simulation import Simulation

from cartpole_perception.estimator import FixationEstimator

from cartpole_control.evaluation.delay import DelayedController
from cartpole_control.evaluation.rollout import evaluate
from cartpole_control.sac.linearization import local_controller
from cartpole_control.sac.policy import SacController, policy_path
from cartpole_control.sac.training import TrainingConfig, policy_stem
from cartpole_control.synthesis.design import EVAL_SEED
from cartpole_control.synthesis.hinf import HinfController, best_controller_path
from cartpole_control.synthesis.hinf_synthesis import closed_loop, hinf_norm, is_stable, synthesize
from cartpole_control.synthesis.limits import (achievable_T, delayed, discrete_plant, poles_and_zeros,
                                               relative_degree, sampled_bound, theorem1_bound)
from cartpole_control.sysid.linear_model import LinearModel

DELAYS = (0, 1, 2, 3, 5)  # [control periods of 20 ms]
CELLS = (("true", 1.0), ("true", 0.9), ("true", 0.8), ("true", 0.7), ("depth", 1.0))
CONTROLLERS = ("sac", "hinf", "hinf_delay_aware", "sac_retrained")  # the last where a _dD policy exists
# limits.json's "delay" entries: (controller, retrained) of each study controller
LIMITS_NAME = {"sac": ("sac", False), "sac_retrained": ("sac", True), "hinf": ("hinf", False),
               "hinf_delay_aware": ("hinf", True)}
EPSILONS = (1e-3, 1e-2, 1e-1, 1.0, 10.0)  # the delay-aware synthesis' candidates (with the shipped one)
CHOICE_EPISODES = 20


def bound_rows(fixations=(1.0, 0.9, 0.8, 0.7), delays=DELAYS, pole_model: str = "point_mass") -> list[dict]:
    """Per (l0, d): Theorem 1 (the paper's, no delay), the sampled bound and what synthesis
    reaches on the delayed ZOH linearization."""
    rows = []
    for l0 in fixations:
        params = CartpoleParams(pole_model=pole_model)
        G = discrete_plant(l0, params)
        poles, zeros = poles_and_zeros(l0, params)
        r0 = relative_degree(G)
        for d in delays:
            rows.append({"l0": l0, "delay": d, "plant": pole_model, "relative_degree": r0,
                         "theorem1": theorem1_bound(poles, zeros), "bound": sampled_bound(poles, zeros, r0, d),
                         "achievable_T": achievable_T(delayed(G, d))})
    return rows


def delay_aware_hinf(sensor: str, l0: float, d: int, pole_model: str = "point_mass",
                     estimator: FixationEstimator | None = None,
                     choice_episodes: int = CHOICE_EPISODES) -> tuple[control.StateSpace, dict]:
    """H-infinity on the cell's shipped model with d periods of input delay in it (nu of the
    shipped record; epsilon the best of EPSILONS and the shipped one by the in-process score of
    the delayed loop on CHOICE_EPISODES scoring episodes); returns the controller and its record."""
    path = best_controller_path(sensor, l0, pole_model=pole_model)
    with open(path) as f:
        rec = json.load(f)
    plant = LinearModel.from_dict(rec["model"])
    model = plant.with_input_delay(d)
    nu = float(rec.get("noise_weight", rec.get("synthesis", {}).get("noise_weight", 1.0)))
    params = CartpoleParams(pole_model=pole_model)
    est = estimator or FixationEstimator(sensor, l0)
    tried = []
    for eps in sorted({float(rec["epsilon"]), *EPSILONS}):
        try:
            # the shipped weights on the plant's states; the register of past forces unweighted
            design = synthesize(model, eps, noise_weight=nu, weighted_states=plant.A.shape[0])
        except RuntimeError:
            continue
        K = design.K
        sim = Simulation(params, fixation_m=l0, seed=EVAL_SEED, render=() if sensor == "true" else (sensor,))
        try:
            got = evaluate(sim, DelayedController(HinfController(K.A, K.B, K.C, K.D, params.force_limit_n), d),
                           est, choice_episodes)["mean_reward"]
        finally:
            sim.close()
        tried.append((got, -eps, design))
    if not tried:
        raise RuntimeError(f"no H-infinity controller for {sensor} l0 = {l0} with {d} periods of delay")
    score, neg_eps, design = max(tried, key=lambda t: (t[0], t[1]))
    return design.K, {"from": os.path.basename(path), "epsilon": -neg_eps, "noise_weight": nu,
                      "gamma": design.gamma, "model_states": int(model.A.shape[0]), "choice_reward": score,
                      "epsilons_tried": {f"{-t[1]:g}": t[0] for t in tried}}


def linear_controllers(sensor: str, l0: float, d: int, pole_model: str = "point_mass",
                       estimator: FixationEstimator | None = None, choice_episodes: int = CHOICE_EPISODES) -> dict:
    """name -> (the controller to run, its linear K for the loop figures): SAC (its local
    linearization for the figures), shipped H-infinity, delay-aware H-infinity."""
    dt = CartpoleParams(pole_model=pole_model).control_period_s
    sac = SacController.load(policy_path(sensor, l0, pole_model), pole_model=pole_model)
    h = HinfController.from_file(best_controller_path(sensor, l0, pole_model=pole_model), pole_model=pole_model)
    Ka, rec = delay_aware_hinf(sensor, l0, d, pole_model, estimator, choice_episodes)
    out = {"sac": (sac, local_controller(sac, dt).state_space(), {}),
           "hinf": (h, control.ss(h.A, h.B, h.C, h.D, dt), {}),
           "hinf_delay_aware": (HinfController(Ka.A, Ka.B, Ka.C, Ka.D, h.limit), Ka, rec)}
    retrained = retrained_policy(sensor, l0, d, pole_model) if d else None
    if retrained is not None:
        pol = SacController.load(retrained, pole_model=pole_model)
        out["sac_retrained"] = (pol, local_controller(pol, dt).state_space(), {"policy": os.path.basename(retrained)})
    return out


def retrained_policy(sensor: str, l0: float, d: int, pole_model: str = "point_mass") -> str | None:
    """The shipped-recipe policy trained with d periods of delay (train_sac.py --delay d), if any."""
    path = policy_stem(sensor, l0, TrainingConfig(delay=d, pole_model=pole_model)) + ".zip"
    return path if os.path.exists(path) else None


def in_process(ctrl, sensor: str, l0: float, d: int, episodes: int, seed: int = 0,
               pole_model: str = "point_mass", estimator: FixationEstimator | None = None) -> dict:
    """score() of `ctrl` answering d periods late, in-process (the graph's Simulation with seed
    `seed`, so the graph run of the same seed starts from the same states), with its rewards."""
    sim = Simulation(CartpoleParams(pole_model=pole_model), fixation_m=l0, seed=seed,
                     render=() if sensor == "true" else (sensor,))
    try:
        return evaluate(sim, DelayedController(ctrl, d), estimator or FixationEstimator(sensor, l0), episodes)
    finally:
        sim.close()


def cell_rows(sensor: str, l0: float, delays=DELAYS, episodes: int = 40, seed: int = 0,
              pole_model: str = "point_mass", progress=None, choice_episodes: int = CHOICE_EPISODES) -> list[dict]:
    """Per (d, controller): the delayed loop's figures on the true linearization and the
    in-process episodes' mean reward and success rate (the same `seed` for every row)."""
    params = CartpoleParams(pole_model=pole_model)
    G = discrete_plant(l0, params)
    poles, zeros = poles_and_zeros(l0, params)
    est = FixationEstimator(sensor, l0)
    rows = []
    for d in delays:
        Gd = delayed(G, d)
        bound = sampled_bound(poles, zeros, relative_degree(G), d)
        for name, (ctrl, K, rec) in linear_controllers(sensor, l0, d, pole_model, est, choice_episodes).items():
            T = closed_loop(Gd, K)
            stable = is_stable(T)
            out = in_process(ctrl, sensor, l0, d, episodes, seed, pole_model, est)
            rows.append({"sensor": sensor, "l0": l0, "plant": pole_model, "delay": d, "controller": name,
                         "bound": bound, "stable_linear": stable, "t_inf": hinf_norm(T) if stable else None,
                         "mean_reward": out["mean_reward"], "success_rate": out["success_rate"],
                         "stderr": out["stderr"], "episodes": episodes, **({"synthesis": rec} if rec else {})})
            if progress is not None:
                progress.update(1)
    return rows


def cached_cell_rows(store_dir: str, sensor: str, l0: float, delays=DELAYS, episodes: int = 40, seed: int = 0,
                     pole_model: str = "point_mass", progress=None,
                     choice_episodes: int = CHOICE_EPISODES) -> list[dict]:
    """cell_rows, kept in STORE/rows_<cell>.json once done: a rerun with the same cell, delays,
    episodes and seed reuses them (the shipped controller and policy files are in the key by
    name and size, so a reshipped one reruns)."""
    files = [best_controller_path(sensor, l0, pole_model=pole_model), policy_path(sensor, l0, pole_model)]
    files += [p for p in (retrained_policy(sensor, l0, d, pole_model) for d in delays if d) if p]
    key = {"sensor": sensor, "l0": l0, "plant": pole_model, "delays": list(delays), "episodes": episodes,
           "seed": seed, "choice_episodes": choice_episodes, "files": {os.path.basename(f): os.path.getsize(f) for f in files}}
    path = os.path.join(store_dir, f"rows_{sensor}_l0_{l0:.2f}_{pole_model}.json")
    if os.path.exists(path):
        with open(path) as f:
            saved = json.load(f)
        if saved.get("key") == key:
            if progress is not None:
                progress.update(len(saved["rows"]))
            return saved["rows"]
    rows = cell_rows(sensor, l0, delays, episodes, seed, pole_model, progress, choice_episodes)
    os.makedirs(store_dir, exist_ok=True)
    with open(path + ".tmp", "w") as f:
        json.dump({"key": key, "rows": rows}, f)
    os.replace(path + ".tmp", path)
    return rows


def _f(x, fmt="{:.2f}") -> str:
    return "-" if x is None else fmt.format(x)


def report_lines(bounds: list[dict], rows: list[dict], graph: list[dict], command: str) -> list[str]:
    lines = ["# Delay as a second limit", "",
             f"`{command}` (cartpole_control/studies/delay_study.py). A delay of d periods (20 ms each): the force "
             "at frame k answers the measurement of frame k - d, 0 N before (the controller node's `delay` "
             "parameter, evaluation/delay.py).", "",
             "## The bound", "",
             "For an unstable pole p and a loop of relative degree r = r0 + d, ||T||inf >= |p|^r x Theorem 1 "
             "(synthesis/limits.py: the maximum modulus principle on z^r T; in discrete time a delay is a zero at "
             "infinity, outside the unit circle). r0 = 1 for the ZOH cartpole, so even at d = 0 the sampled bound is "
             "|p| = 1.068 above the paper's Theorem 1 figure. 'synthesis reaches' is the smallest ||T||inf of a "
             "T-only H-infinity design on the delayed linearization (control weight 1e-4); it stays above the bound "
             "and falls toward it as the weight goes to 0 (the cart's double pole at 1 makes the bound an infimum; "
             "with those poles moved inside, synthesis meets it to 0.5%: test/test_delay.py).", "",
             "| l0 | d | Theorem 1 (paper) | sampled bound | synthesis reaches |", "|---|---|---|---|---|"]
    for b in bounds:
        lines.append(f"| {b['l0']} | {b['delay']} | {b['theorem1']:.3f} | {b['bound']:.3f} | {b['achievable_T']:.3f} |")
    lines += ["", "## Does the bound order the cells?", "",
              "Spearman's rank correlation between the sampled bound and the mean reward over the true-z rows "
              "(every l0 and d) of each controller: -1 would mean the reward falls exactly in the bound's order.", ""]
    for name in CONTROLLERS:
        sel = [r for r in rows if r["controller"] == name and r["sensor"] == "true"]
        if len(sel) >= 3:
            rho = spearmanr([r["bound"] for r in sel], [r["mean_reward"] for r in sel])[0]
            lines.append(f"- {name}: rho = {rho:.2f} over {len(sel)} rows")
    lines += ["", "## Reward against delay", "",
              "In-process, the graph's Simulation, perception and DelayedController, the same initial states for "
              "every row; 'sac' is the shipped policy (trained without delay), 'hinf' the cell's best shipped "
              "H-infinity controller (synthesized without delay), 'hinf_delay_aware' H-infinity synthesized on the "
              "same identified model with the delay in it. 'linear loop': the controller (SAC: its local "
              "linearization) closed with the delayed true linearization, ||T||inf where stable.", "",
              "| sensor | l0 | d | bound | controller | linear loop ||T||inf | mean reward (se) | success |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        loop = _f(r["t_inf"]) if r["stable_linear"] else "unstable"
        lines.append(f"| {r['sensor']} | {r['l0']} | {r['delay']} | {r['bound']:.2f} | {r['controller']} | {loop} | "
                     f"{r['mean_reward']:.1f} ({r['stderr']:.1f}) | {r['success_rate']:.2f} |")
    if graph:
        lines += ["", "## Through the ROS graph", "",
                  "The same controllers run by the graph with the controller node's `delay` parameter (lockstep, "
                  "scripts/run_graph.py --delay), beside the in-process figure of the same cell.", "",
                  "| sensor | l0 | d | controller | graph mean reward (se) | in-process mean reward (se) |",
                  "|---|---|---|---|---|---|"]
        for g in graph:
            lines.append(f"| {g['sensor']} | {g['l0']} | {g['delay']} | {g['controller']} | "
                         f"{g['mean_reward']:.1f} ({g['stderr']:.1f}) | {g['in_process']:.1f} ({g['in_process_se']:.1f}) |")
    return lines


def reward_figure(rows: list[dict], bounds: list[dict], path: str) -> None:
    """Mean reward against d, one panel per cell, one line per controller; the sampled bound of
    the cell's l0 against d on a second axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted({(r["sensor"], r["l0"]) for r in rows}, key=lambda c: (c[0] != "true", -c[1]))
    fig, axes = plt.subplots(1, len(cells), figsize=(3.3 * len(cells), 3.2), sharey=True, squeeze=False)
    for ax, (s, l0) in zip(axes[0], cells):
        for name in CONTROLLERS:
            pts = sorted((r["delay"], r["mean_reward"], r["stderr"]) for r in rows
                         if (r["sensor"], r["l0"], r["controller"]) == (s, l0, name))
            if pts:
                d, m, se = map(np.array, zip(*pts))
                ax.errorbar(d, m, yerr=se, marker="o", ms=3, capsize=2, label=name)
        b = sorted((x["delay"], x["bound"]) for x in bounds if x["l0"] == l0)
        if b:
            twin = ax.twinx()
            twin.plot(*zip(*b), "k--", lw=1, label="sampled bound")
            twin.set_ylim(0, max(x["bound"] for x in bounds) * 1.1)
            if (s, l0) == cells[-1]:
                twin.set_ylabel("bound on ||T||inf")
        ax.set_title(f"{s} z, l0 = {l0}", fontsize=9)
        ax.set_xlabel("delay d [periods]")
        ax.set_ylim(0, 520)
    axes[0][0].set_ylabel("mean reward")
    axes[0][0].legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def limits_entries(rows: list[dict]) -> list[dict]:
    """The rows as limits.json's "delay" entries (issue 34's schema)."""
    out = []
    for r in rows:
        controller, retrained = LIMITS_NAME[r["controller"]]
        out.append({"sensor": r["sensor"], "l0": r["l0"], "controller": controller, "delay": r["delay"],
                    "retrained": retrained, "mean_reward": r["mean_reward"], "success_rate": r["success_rate"],
                    "bound": r["bound"]})
    return out


def write_report(bounds, rows, graph, out_dir: str, command: str) -> None:
    """delay.json, delay.md and delay.png in out_dir, and the delay entries into its limits report
    (local_loops.with_delay) where there is one."""
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "delay.json"), "w") as f:
        json.dump({"command": command, "bounds": bounds, "cells": rows, "graph": graph}, f, indent=1)
    with open(os.path.join(out_dir, "delay.md"), "w") as f:
        f.write("\n".join(report_lines(bounds, rows, graph, command)) + "\n")
    reward_figure(rows, bounds, os.path.join(out_dir, "delay.png"))
    if os.path.exists(os.path.join(out_dir, "limits.json")):
        from cartpole_control.studies.local_loops import with_delay

        with_delay(out_dir, limits_entries(rows))
