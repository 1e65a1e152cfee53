#!/usr/bin/env python3
"""Synthesize, check and ship H-infinity controllers from recorded bags (Appendix C and D).

For each cell (fixation l0, sensor) and identification method: identify --datasets models on
random budgets of --samples samples from bags/sysid/<sensor>_l0_<l0>/ (scripts/collect_sysid.py),
synthesize a discrete-time H-infinity controller on each (bounded time, SLICOT SB10DD with
gamma bisection), check it (internally stable with the model and with the true ZOH
linearization), score it in the sim with that sensor's perception (mean reward over
--eval-episodes episodes from the paper's initial states, seed 12345, not a sweep seed), and
ship the dataset of median score to cartpole_control/controllers/hinf_<method>_<sensor>_l0_<l0>.json
with its model, gamma, ||T||_inf (true plant), the Theorem 1 bound, its maximum stabilized
initial angle (bisection), the scores of all datasets and the command.

epsilon (the control-effort weight) is chosen as in the paper, by cross-validation at l0 = 1.0
and then kept for every fixation: with --epsilon auto, per sensor, the value of --epsilon-grid
with the best mean reward, averaged over the --methods' models of l0 = 1.0 data (written to
controllers/epsilon.json). The paper's values were 5e-3 (true z) and 1e-6 (depth, RGB).
With --noise-weight auto the output-noise weight nu (hinf_synthesis.py; Appendix C's is 1) is
cross-validated jointly with epsilon over --epsilon-grid x --noise-weight-grid, the same way:
what a perception's error costs the loop is measured in the sim with that perception.

Examples:
  python scripts/synthesize.py --fixations 1.0 --sensors true
  python scripts/synthesize.py --fixations 1.0 0.9 0.8 0.7 --sensors true depth rgb --epsilon auto
  python scripts/synthesize.py --fixations 1.0 0.9 0.8 0.7 --sensors true --pole-model uniform_rod \
      --methods fullstate arxhk n4sid --epsilon auto
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cartpole_control.design import METHODS, design, identify, max_angle, score  # noqa: E402
from cartpole_control.hinf import CONTROLLER_DIR, controller_path, save_controller  # noqa: E402
from cartpole_control.hinf_synthesis import PAPER_EPSILON  # noqa: E402
from cartpole_control.sysid.trajectories import from_bags, total_samples  # noqa: E402
from cartpole_sim.cells import PLANT_SUFFIX, cell_name  # noqa: E402
from cartpole_sim.model import POLE_MODELS, CartpoleParams  # noqa: E402

EPSILON_GRID = (1e-6, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
NOISE_WEIGHT_GRID = (1.0, 10.0, 100.0)


def cell_bags(root: str, sensor: str, fixation: float, pole_model: str = "point_mass") -> str:
    return os.path.join(root, cell_name(sensor, fixation, pole_model))


def load(root, sensor, fixation, pole_model="point_mass", cache={}):
    key = (root, sensor, fixation, pole_model)
    if key not in cache:
        cache[key] = from_bags([cell_bags(root, sensor, fixation, pole_model)])
    return cache[key]


def design_or_none(model, eps, fixation, nu=1.0, params=CartpoleParams()):
    try:
        return design(model, eps, fixation, params, noise_weight=nu)
    except RuntimeError:  # no stabilizing controller for this model and epsilon
        return None, None


def choose_weights(root, sensor, methods, samples, eps_grid, nu_grid, seed, episodes,
                   params=CartpoleParams()) -> tuple[float, float, list]:
    """(eps, nu, scores): the pair of best mean reward at l0 = 1.0, averaged over the methods."""
    trajs = load(root, sensor, 1.0, params.pole_model)
    budget = min(samples, total_samples(trajs))
    models = [identify(trajs, m, 1.0, budget, seed) for m in methods]
    scores = []
    pairs = [(e, n) for e in eps_grid for n in nu_grid]
    for eps, nu in tqdm(pairs, desc=f"epsilon x nu {sensor}", leave=False):
        per = {}
        for m, model in zip(methods, models):
            d, rec = design_or_none(model, eps, 1.0, nu, params)
            per[m] = score(d.K, 1.0, sensor, episodes, params=params)["mean_reward"] if d is not None and rec["stable_with_true"] else 0.0
        scores.append({"epsilon": eps, "noise_weight": nu, "mean_reward": float(np.mean(list(per.values()))),
                       "per_method": per})
    best = max(scores, key=lambda s: s["mean_reward"])
    return best["epsilon"], best["noise_weight"], scores


def ship_cell(root, sensor, fixation, method, samples, datasets, epsilon, seed, out_dir, command, episodes,
              nu=1.0, data_sensor=None, params=CartpoleParams()):
    data_sensor = data_sensor or sensor
    pole = params.pole_model
    trajs = load(root, data_sensor, fixation, pole)
    budget = min(samples, total_samples(trajs))
    runs = []
    for k in range(datasets):
        model = identify(trajs, method, fixation, budget, seed + k)
        d, rec = design_or_none(model, epsilon, fixation, nu, params)
        if d is None:
            runs.append((-1.0, k, None, None, model))
            continue
        rec["score"] = score(d.K, fixation, sensor, episodes, params=params) if rec["stable_with_true"] else \
            {"mean_reward": 0.0, "success_rate": 0.0}
        runs.append((rec["score"]["mean_reward"], k, d, rec, model))
    ranked = sorted(runs, key=lambda r: r[0])
    pick = ranked[len(ranked) // 2]  # the median dataset (upper median if even)
    if pick[2] is None:
        pick = next(r for r in reversed(ranked) if r[2] is not None) if any(r[2] for r in runs) else None
    if pick is None:
        raise RuntimeError(f"no dataset of {method} {sensor} l0={fixation} gave a controller")
    _, k, d, rec, model = pick
    rec["max_angle_deg"] = max_angle(d.K, fixation, sensor, params=params) if rec["stable_with_true"] else 0.0
    rewards = [r[0] for r in sorted(runs, key=lambda r: r[1])]
    record = {"fixation": fixation, "sensor": sensor, "pole_model": pole, "method": method, "samples": budget,
              "dataset": k, **rec,
              "mean_reward_all_datasets": rewards,
              "mean_reward_quartiles": [float(np.percentile(rewards, q)) for q in (25, 50, 75)],
              "eval_episodes": episodes, "model": model.to_dict(),
              "bags": os.path.relpath(cell_bags(root, data_sensor, fixation, pole), ROOT), "data_sensor": data_sensor,
              "seed": seed, "command": command}
    path = os.path.join(out_dir, os.path.basename(controller_path(sensor, fixation, method, pole_model=pole)))
    save_controller(path, d.K, record)
    return path, record


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0])
    ap.add_argument("--sensors", nargs="+", choices=("true", "depth", "rgb"), default=["true"])
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=["arxhk"])
    ap.add_argument("--samples", type=int, default=20000, help="identification budget (paper: up to 20,000)")
    ap.add_argument("--datasets", type=int, default=7, help="random datasets; the median one ships")
    ap.add_argument("--epsilon", default="auto", help="'auto', 'paper' or a number")
    ap.add_argument("--epsilon-grid", type=float, nargs="+", default=list(EPSILON_GRID))
    ap.add_argument("--noise-weight", default="1",
                    help="output-noise weight nu: a number (Appendix C: 1) or 'auto' (cross-validated "
                         "with epsilon at l0 = 1.0; needs --epsilon auto)")
    ap.add_argument("--noise-weight-grid", type=float, nargs="+", default=list(NOISE_WEIGHT_GRID))
    ap.add_argument("--eval-episodes", type=int, default=20, help="episodes scoring each controller")
    ap.add_argument("--data-sensor", choices=("true", "depth", "rgb"), default=None,
                    help="identify on that sensor's bags instead of the cell's own (e.g. true: a design from "
                         "true-z data, scored and shipped for an image cell; the record's data_sensor says so)")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default="point_mass",
                    help="the plant (uniform_rod: the paper's PyBullet pole): its bags "
                         "(<sensor>_l0_<l0>_rod), checks, scores and shipped names (..._rod.json); "
                         "epsilon.json keys its choice as <sensor>_rod")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bags-root", default=os.path.join(ROOT, "bags", "sysid"))
    ap.add_argument("--out", default=CONTROLLER_DIR)
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)  # the CNNs at batch 1: more threads only contend (see Perception)
    if a.samples < 100 or a.datasets < 1:
        ap.error("--samples must be >= 100 and --datasets >= 1")
    if a.noise_weight == "auto" and a.epsilon != "auto":
        ap.error("--noise-weight auto is cross-validated with epsilon: give --epsilon auto too")
    if a.noise_weight != "auto":
        try:
            if not float(a.noise_weight) > 0:
                raise ValueError
        except ValueError:
            ap.error(f"--noise-weight must be 'auto' or a positive number, got {a.noise_weight!r}")
    command = " ".join(["python", "scripts/synthesize.py"] + (argv if argv is not None else sys.argv[1:]))
    os.makedirs(a.out, exist_ok=True)
    eps_path = os.path.join(a.out, "epsilon.json")
    chosen = json.load(open(eps_path)) if os.path.exists(eps_path) else {}
    results = []
    params = CartpoleParams(pole_model=a.pole_model)
    pole_flag = "" if a.pole_model == "point_mass" else f" --pole-model {a.pole_model}"
    for sensor in a.sensors:
        key = sensor + PLANT_SUFFIX[a.pole_model]  # epsilon.json's entry for this sensor and plant
        for f in a.fixations:
            data = a.data_sensor or sensor
            if not os.path.isdir(cell_bags(a.bags_root, data, f, a.pole_model)):
                ap.error(f"no recorded data for {data} l0={f}: run python scripts/collect_sysid.py "
                         f"--fixations {f:g} --sensors {data}{pole_flag}")
        nu = 1.0 if a.noise_weight == "auto" else float(a.noise_weight)
        if a.epsilon == "auto":
            if a.data_sensor:
                ap.error("--data-sensor needs --epsilon (and --noise-weight) given as numbers")
            if key not in chosen:
                nu_grid = a.noise_weight_grid if a.noise_weight == "auto" else [nu]
                eps, nu_best, scores = choose_weights(a.bags_root, sensor, a.methods, a.samples, a.epsilon_grid,
                                                      nu_grid, a.seed, a.eval_episodes, params)
                chosen[key] = {"pole_model": a.pole_model, "epsilon": eps, "noise_weight": nu_best, "scores": scores, "methods": a.methods,
                                  "criterion": f"best mean reward over {a.eval_episodes} episodes, "
                                               f"averaged over the methods' models of l0 = 1.0 data",
                                  "command": command}
                with open(eps_path, "w") as fh:
                    json.dump(chosen, fh, indent=1)
            eps = chosen[key]["epsilon"]
            if a.noise_weight == "auto":
                nu = chosen[key].get("noise_weight", 1.0)
        elif a.epsilon == "paper":
            eps = PAPER_EPSILON[sensor]
        else:
            eps = float(a.epsilon)
        for f in a.fixations:
            for method in a.methods:
                path, rec = ship_cell(a.bags_root, sensor, f, method, a.samples, a.datasets, eps,
                                      a.seed, a.out, command, a.eval_episodes, nu, a.data_sensor, params)
                print(f"{method:9s} {sensor:5s} l0={f:.2f}{PLANT_SUFFIX[a.pole_model]} eps={eps:g} nu={nu:g}: gamma {rec['gamma']:.1f}  "
                      f"||T|| {rec['hinf_T']:.3f} (bound {rec['bound']:.3f})  reward "
                      f"{rec['score']['mean_reward']:.0f} (datasets' median {rec['mean_reward_quartiles'][1]:.0f})"
                      f"  max angle {rec['max_angle_deg']:.2f} deg  -> {os.path.relpath(path, ROOT)}", file=sys.stderr)
                results.append({**{k: rec[k] for k in ("fixation", "sensor", "pole_model", "method", "samples", "epsilon",
                                                       "noise_weight", "gamma", "hinf_T", "bound", "max_angle_deg")},
                                "mean_reward": rec["score"]["mean_reward"]})
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
