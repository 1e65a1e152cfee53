#!/usr/bin/env python3
"""Tab. 2 and Fig. 4 of the paper from our recorded bags, with the paper's values beside ours.

Tab. 2: the maximum stabilized initial angle of an H-infinity controller synthesized on a
full-state least-squares model fit to 100 trajectories, tested with the three observations
(true z, depth CNN, RGB CNN), and of one synthesized on an N4SID model of true z.
Fig. 4: ARXHK sample complexity - the maximum stabilized angle against the identification
budget (100 to 20,000 samples), median and quartiles over --datasets random datasets, per
fixation, one panel per observation; N4SID beside it (dashed) unless --fig4-methods arxhk.

Identification check: per fixation, the poles and zeros of each method's model (20,000
samples of true-z data, dataset 0) beside the analytic ones of the ZOH linearization, and of
ARXHK and N4SID on h + l0 theta computed from the recorded states (the output without its
sin nonlinearity) (ident.md).

Noise study (beyond the paper): the same true-z bags with white noise of --noise-sigmas [m]
added to z, ARXHK and N4SID at 20,000 samples on --noise-datasets datasets: how many of the
resulting controllers are internally stable with the true plant. It measures how much
perception error identification tolerates (our CNNs err by 12-53 mm RMS, the paper's 0.5-4 mm).

Closed-loop noise: the cell's default shipped true-z controller run in-process on true z plus
white noise of --noise-sigmas, --noise-episodes episodes (seed 12345): the perception error a
controller tolerates once it is designed (closed_loop_noise.md).

Shipped controllers: one row per file in cartpole_control/controllers/ (shipped.md): its
epsilon, gamma, ||T||_inf with the true plant against the bound, validation reward and
maximum stabilized angle, and which one the graph uses by default ("best").

Every design is checked (internal stability with the model and the true ZOH plant) and
carries gamma, ||T||_inf with the true plant and the Theorem 1 bound. Results are cached in
OUT/cache.jsonl as they are computed, so an interrupted report resumes. epsilon per sensor is
read from cartpole_control/controllers/epsilon.json (scripts/synthesize.py --epsilon auto),
else the paper's values. With --json the last stdout line is a JSON list of objects with
fixation, sensor, method, samples, gamma, hinf_T, bound, max_angle_deg.

Example:
  python scripts/control_report.py --fixations 1.0 0.9 0.8 0.7 --sensors true depth rgb --json
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cartpole_control.design import EVAL_SEED, design, identify, max_angle  # noqa: E402
from cartpole_control.hinf import CONTROLLER_DIR, METHODS, HinfController, controller_path  # noqa: E402
from cartpole_control.rollout import evaluate as rollout_evaluate  # noqa: E402
from cartpole_sim.simulation import Simulation  # noqa: E402
from cartpole_control.hinf_synthesis import PAPER_EPSILON  # noqa: E402
from cartpole_sim.paper import PAPER  # noqa: E402
from cartpole_control.limits import poles_and_zeros  # noqa: E402
from cartpole_control.sysid.trajectories import Trajectory, from_bags, total_samples  # noqa: E402

BUDGETS = (100, 1000, 5000, 10000, 15000, 20000)  # Appendix D
TAB2_TRAJECTORIES = 100
NOISE_SIGMAS_M = (0.0, 0.0005, 0.001, 0.002, 0.005, 0.013)
IO_METHODS = ("arxhk", "n4sid")  # the input/output methods: the full-state fit never sees z


def paper_tab2() -> dict:
    try:
        with open(PAPER) as f:
            rows = json.load(f)["tab2_max_stabilized_angle_deg"]["rows"]
        return {r[0]: r[1:] for r in rows}
    except (OSError, KeyError, ValueError):
        return {}


class Cache:
    def __init__(self, path: str) -> None:
        self.path, self.rows = path, {}
        if os.path.exists(path):
            with open(path) as f:
                for line in f:
                    try:
                        row = json.loads(line)
                    except ValueError:
                        continue  # a line torn by a kill
                    self.rows[row["key"]] = row

    def get(self, key: str):
        return self.rows.get(key)

    def put(self, row: dict) -> None:
        self.rows[row["key"]] = row
        with open(self.path, "a") as f:
            f.write(json.dumps(row) + "\n")


def evaluate(cache, trajs, method, fixation, samples, dataset, epsilon, sensors, data_sensor,
             iterations, trajectories=None, nu=1.0):
    """One design (cached): identify, synthesize, check, and the angle for each test sensor."""
    key = f"{method}|{data_sensor}|{fixation:.2f}|{samples}|{trajectories}|{dataset}|{epsilon:g}|{','.join(sensors)}"
    key += "" if nu == 1.0 else f"|nu{nu:g}"
    row = cache.get(key)
    if row is not None:
        return row
    data = trajs
    if trajectories is not None:  # Tab. 2: a number of whole trajectories
        idx = np.random.default_rng(dataset).permutation(len(trajs))[:trajectories]
        data = [trajs[i] for i in idx]
        samples = None
    try:
        model = identify(data, method, fixation, samples, dataset)
    except ValueError as e:  # too few samples for the method (N4SID's horizon 10 needs 40 windows)
        row = {"key": key, "fixation": fixation, "method": method, "data_sensor": data_sensor,
               "samples": samples, "dataset": dataset, "epsilon": epsilon, "gamma": None, "hinf_T": None,
               "bound": None, "error": str(e), "angles": {}}
        cache.put(row)
        return row
    row = {"key": key, "fixation": fixation, "method": method, "data_sensor": data_sensor,
           "samples": model.provenance["samples"], "dataset": dataset, "epsilon": epsilon, "noise_weight": nu}
    try:
        d, rec = design(model, epsilon, fixation, noise_weight=nu)
        row.update({k: rec[k] for k in ("gamma", "hinf_T", "bound", "stable_with_model", "stable_with_true")})
        row["angles"] = {s: (max_angle(d.K, fixation, s, iterations) if rec["stable_with_true"] else 0.0)
                         for s in sensors}
    except RuntimeError as e:  # no stabilizing controller for this model
        row.update({"gamma": None, "hinf_T": None, "bound": None, "error": str(e),
                    "angles": {s: 0.0 for s in sensors}})
    cache.put(row)
    return row


def roots(values) -> str:
    out = []
    for r in sorted(np.asarray(values, complex), key=lambda c: (c.real, c.imag)):
        out.append(f"{r.real:+.3f}{r.imag:+.3f}j" if abs(r.imag) > 1e-6 else f"{r.real:+.3f}")
    return " ".join(out)


def ident_rows(trajs, fixation) -> list[str]:
    """Markdown rows: the analytic ZOH roots and each method's on 20,000 true-z samples; then
    the input/output methods on h + l0 theta from the recorded states (z without the sin)."""
    p, q = poles_and_zeros(fixation)
    budget = min(20000, total_samples(trajs))
    rows = [f"| {fixation:.1f} | analytic (ZOH) | {roots(p)} | {roots(q)} |"]
    for m in METHODS:
        model = identify(trajs, m, fixation, budget, 0)
        rows.append(f"| {fixation:.1f} | {m} | {roots(model.poles())} | {roots(model.zeros())} |")
    linear = [Trajectory(t.state, t.state[:, 0] + fixation * t.state[:, 2], t.u) for t in trajs]
    for m in IO_METHODS:
        model = identify(linear, m, fixation, budget, 0)
        rows.append(f"| {fixation:.1f} | {m}, on h + l0 theta | {roots(model.poles())} | {roots(model.zeros())} |")
    return rows


def shipped_table(fixations) -> str:
    """The shipped controllers' records, one row per (sensor, l0, method)."""
    lines = ["| sensor | l0 | method | epsilon | nu | gamma | ||T||inf (true plant) | bound | reward (validation) "
             "| max angle [deg] | default |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for sensor in ("true", "depth", "rgb"):
        for f in fixations:
            best = controller_path(sensor, f, "best")
            for m in METHODS:
                path = controller_path(sensor, f, m)
                if not os.path.exists(path):
                    continue
                with open(path) as fh:
                    r = json.load(fh)
                t = "unstable" if not r["stable_with_true"] else f"{r['hinf_T']:.2f}"
                lines.append(f"| {sensor} | {f:.1f} | {m} | {r['epsilon']:g} | {r.get('noise_weight', 1.0):g} | "
                             f"{r['gamma']:.0f} | {t} | "
                             f"{r['bound']:.2f} | {r['score']['mean_reward']:.0f} | {r['max_angle_deg']:.2f} | "
                             f"{'yes' if path == best else ''} |")
    return "\n".join(lines)


class NoisyZ:
    """True z plus white Gaussian noise of sigma_m [m]: a perception of known error."""

    def __init__(self, sigma_m: float, seed: int) -> None:
        self.sigma_m, self.rng = float(sigma_m), np.random.default_rng(seed)

    def from_frame(self, frame) -> float:
        return float(frame.z_m) + self.sigma_m * float(self.rng.standard_normal())


def closed_loop_noise(cache, fixation, sigmas, episodes, sensor="true") -> list[dict]:
    """Mean reward of the default controller of the cell (sensor, l0) on true z plus white
    noise of each sigma (cached): how much perception error it takes before it falls."""
    path = controller_path(sensor, fixation, "best")
    if not os.path.exists(path):
        return []
    rows = []
    for sigma in sigmas:
        with open(path, "rb") as fh:  # keyed on the file's content: a re-synthesized controller is rerun
            digest = hashlib.sha1(fh.read()).hexdigest()[:12]
        key = f"closedloop|{os.path.basename(path)}|{digest}|{sigma:g}|{episodes}"
        row = cache.get(key)
        if row is None:
            sim = Simulation(fixation_m=fixation, seed=EVAL_SEED)
            try:
                res = rollout_evaluate(sim, HinfController.from_file(path), NoisyZ(sigma, EVAL_SEED), episodes)
            finally:
                sim.close()
            row = {"key": key, "fixation": fixation, "sensor": sensor, "controller": os.path.basename(path), "sigma_m": sigma,
                   "mean_reward": res["mean_reward"], "success_rate": res["success_rate"]}
            cache.put(row)
        rows.append(row)
    return rows


def noise_design(cache, trajs, method, fixation, sigma_m, dataset, epsilon) -> dict:
    """One design (cached) on true-z data with white noise of sigma_m [m] added to z."""
    key = f"noise|{method}|{fixation:.2f}|{sigma_m:g}|{dataset}|{epsilon:g}"
    row = cache.get(key)
    if row is not None:
        return row
    rng = np.random.default_rng(1000 + dataset)
    noisy = [Trajectory(t.state, t.z + sigma_m * rng.standard_normal(len(t.z)), t.u) for t in trajs]
    model = identify(noisy, method, fixation, min(20000, total_samples(trajs)), dataset)
    row = {"key": key, "fixation": fixation, "method": method, "sigma_m": sigma_m, "dataset": dataset}
    try:
        _, rec = design(model, epsilon, fixation)
        row.update({"stable_with_true": rec["stable_with_true"], "hinf_T": rec["hinf_T"], "gamma": rec["gamma"]})
    except RuntimeError as e:
        row.update({"stable_with_true": False, "hinf_T": None, "gamma": None, "error": str(e)})
    cache.put(row)
    return row


def noise_table(rows, fixations, sigmas) -> str:
    head = "| l0 | method | " + " | ".join(f"{1000 * s:g} mm" for s in sigmas) + " |"
    lines = [head, "|---|---|" + "---|" * len(sigmas)]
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


def plot_fig4(rows, fixations, sensors, methods, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(sensors), figsize=(4.2 * len(sensors), 3.4), squeeze=False)
    styles = {"arxhk": ("-", "o"), "n4sid": ("--", "s")}
    for ax, s in zip(axes[0], sensors):
        for i, f in enumerate(fixations):
            for m in methods:
                pts = {}
                for r in rows:
                    if (r["data_sensor"] == s and r["fixation"] == f and r["method"] == m and r.get("fig4")
                            and s in r["angles"]):
                        pts.setdefault(r["samples"], []).append(r["angles"][s])
                if not pts:
                    continue
                xs = sorted(pts)
                q = np.array([np.percentile(pts[x], [25, 50, 75]) for x in xs])
                ls, mk = styles[m]
                ax.plot(xs, q[:, 1], ls, marker=mk, color=f"C{i}", label=f"{m}, l0 = {f:.1f}")
                ax.fill_between(xs, q[:, 0], q[:, 2], color=f"C{i}", alpha=0.15)
        ax.set_xscale("log")
        ax.set_xlabel("identification samples")
        ax.set_ylabel("max stabilized angle [deg]")
        ax.set_title(f"H-inf on identified model, {s}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0, 0.9, 0.8, 0.7])
    ap.add_argument("--sensors", nargs="+", choices=("true", "depth", "rgb"), default=["true"])
    ap.add_argument("--budgets", type=int, nargs="+", default=list(BUDGETS))
    ap.add_argument("--datasets", type=int, default=7, help="random datasets per budget (paper: 7)")
    ap.add_argument("--iterations", type=int, default=10, help="bisection steps (15 deg / 2^k)")
    ap.add_argument("--bags-root", default=os.path.join(ROOT, "bags", "sysid"))
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "control"))
    ap.add_argument("--skip-fig4", action="store_true")
    ap.add_argument("--fig4-sensors", nargs="+", choices=("true", "depth", "rgb"), default=None,
                    help="the data Fig. 4 identifies on (default: --sensors); each image panel costs "
                         "about 670 designs")
    ap.add_argument("--fig4-methods", nargs="+", choices=IO_METHODS, default=list(IO_METHODS),
                    help="identification methods on the sample-complexity plot (paper: ARXHK)")
    ap.add_argument("--noise-sigmas", type=float, nargs="*", default=list(NOISE_SIGMAS_M),
                    help="noise study: white-noise std on z [m] (none: skip the study)")
    ap.add_argument("--noise-datasets", type=int, default=5)
    ap.add_argument("--noise-episodes", type=int, default=20, help="closed-loop noise: episodes per sigma")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)  # the CNNs at batch 1: more threads only contend (see Perception)
    fig4_sensors = a.fig4_sensors or a.sensors
    os.makedirs(a.out, exist_ok=True)
    cache = Cache(os.path.join(a.out, "cache.jsonl"))
    eps_file = os.path.join(CONTROLLER_DIR, "epsilon.json")
    chosen = json.load(open(eps_file)) if os.path.exists(eps_file) else {}
    eps = {s: chosen.get(s, {}).get("epsilon", PAPER_EPSILON[s]) for s in ("true", "depth", "rgb")}
    nu = {s: chosen.get(s, {}).get("noise_weight", 1.0) for s in ("true", "depth", "rgb")}
    rows, out = [], []
    closed = [r for s in a.sensors for f in a.fixations
              for r in closed_loop_noise(cache, f, a.noise_sigmas, a.noise_episodes, s)]
    jobs = [("tab2", f, None) for f in a.fixations]
    if not a.skip_fig4:
        jobs += [("fig4", f, s) for s in fig4_sensors for f in a.fixations]
    jobs += [("noise", f, None) for f in a.fixations] if a.noise_sigmas else []
    jobs += [("ident", f, None) for f in a.fixations]
    ident = ["| l0 | model | poles | zeros |", "|---|---|---|---|"]
    total = len(a.fixations) * 2 + (0 if a.skip_fig4 else len(fig4_sensors) * len(a.fixations) * len(a.budgets) * a.datasets * len(a.fig4_methods))
    total += len(a.fixations) * len(IO_METHODS) * len(a.noise_sigmas) * a.noise_datasets
    noise_rows = []
    bar = tqdm(total=total, desc="designs", unit="design")
    for kind, f, s in jobs:
        cell = os.path.join(a.bags_root, f"{s or 'true'}_l0_{f:.2f}")
        if not os.path.isdir(cell):
            print(f"control_report: no data in {cell} (scripts/collect_sysid.py); skipped", file=sys.stderr)
            continue
        trajs = from_bags([cell])
        if kind == "ident":
            ident += ident_rows(trajs, f)
            continue
        if kind == "noise":
            for m in IO_METHODS:
                for sigma in a.noise_sigmas:
                    for k in range(a.noise_datasets):
                        noise_rows.append(noise_design(cache, trajs, m, f, sigma, k, eps["true"]))
                        bar.update(1)
            continue
        if kind == "tab2":  # the full-state design with each perception's weights, tested with it
            fs = [evaluate(cache, trajs, "fullstate", f, None, 0, eps[s], [s], "true", a.iterations,
                           trajectories=TAB2_TRAJECTORIES, nu=nu[s]) for s in a.sensors]
            r2 = evaluate(cache, trajs, "n4sid", f, min(20000, total_samples(trajs)), 0, eps["true"],
                          ["true"], "true", a.iterations)
            bar.update(2)
            rows += [dict(r, tab2=True) for r in fs] + [dict(r2, tab2=True)]
            continue
        for b in a.budgets:
            if b > total_samples(trajs):
                bar.update(a.datasets)
                continue
            for m in a.fig4_methods:
                for k in range(a.datasets):
                    r = evaluate(cache, trajs, m, f, b, k, eps[s], [s], s, a.iterations, nu=nu[s])
                    rows.append(dict(r, fig4=True))
                    bar.update(1)
    bar.close()
    paper = paper_tab2()
    lines = ["| l0 | full-state, true z | full-state, depth | full-state, RGB | N4SID, true z | bound (ZOH) |",
             "|---|---|---|---|---|---|"]
    for f in a.fixations:
        fs = [r for r in rows if r.get("tab2") and r["method"] == "fullstate" and r["fixation"] == f]
        n4 = next((r for r in rows if r.get("tab2") and r["method"] == "n4sid" and r["fixation"] == f), None)
        if not fs:
            continue
        p = paper.get(f, [None] * 4)
        angle = {s: r["angles"][s] for r in fs for s in r["angles"]}
        cells = [angle.get(s) for s in ("true", "depth", "rgb")] + [n4["angles"]["true"] if n4 else None]
        fmt = [("-" if v is None else f"{v:.2f}") + ("" if pv is None else f" ({pv:.2f})") for v, pv in zip(cells, p)]
        lines.append(f"| {f:.1f} | " + " | ".join(fmt) + f" | {fs[0]['bound']:.3f} |")
    table = "\n".join(lines)
    with open(os.path.join(a.out, "tab2.md"), "w") as fh:
        fh.write("Maximum stabilized initial angle [deg], ours (paper's in parentheses). Full-state columns: "
                 f"one model fit to {TAB2_TRAJECTORIES} true-z trajectories, a controller synthesized with each "
                 "perception's (epsilon, nu) from controllers/epsilon.json, tested with that perception.\n\n"
                 + table + "\n")
    print(table, file=sys.stderr)
    with open(os.path.join(a.out, "shipped.md"), "w") as fh:
        fh.write("The shipped H-infinity controllers (scripts/synthesize.py); reward: mean over the "
                 "validation episodes (seed 12345) with the cell's perception.\n\n" + shipped_table(a.fixations) + "\n")
    with open(os.path.join(a.out, "ident.md"), "w") as fh:
        fh.write("Poles and zeros of the identified models (20,000 samples of true-z data, dataset 0) "
                 "beside the analytic ZOH linearization's; the 'on h + l0 theta' rows fit the output computed "
                 "from the recorded states without the sin of z = h + l0 sin(theta).\n\n" + "\n".join(ident) + "\n")
    if closed:
        lines = ["| l0 | designed for | controller | " + " | ".join(f"{1000 * s:g} mm" for s in a.noise_sigmas) + " |",
                 "|---|---|---|" + "---|" * len(a.noise_sigmas)]
        for sensor in a.sensors:
            for f in a.fixations:
                rs = [r for r in closed if r["fixation"] == f and r.get("sensor", "true") == sensor]
                if rs:
                    lines.append(f"| {f:.1f} | {sensor} | {rs[0]['controller']} | " + " | ".join(
                        f"{r['mean_reward']:.0f} ({r['success_rate']:.2f})" for r in rs) + " |")
        with open(os.path.join(a.out, "closed_loop_noise.md"), "w") as fh:
            fh.write(f"Mean reward (success rate) over {a.noise_episodes} episodes of each cell's default shipped "
                     "controller (designed on that perception's data with its weights) on true z plus white "
                     "noise of the given standard deviation (seed 12345).\n\n" + "\n".join(lines) + "\n")
        print("\n".join(lines), file=sys.stderr)
    if noise_rows:
        nt = noise_table(noise_rows, a.fixations, a.noise_sigmas)
        with open(os.path.join(a.out, "noise.md"), "w") as fh:
            fh.write("Controllers internally stable with the true plant, of datasets identified from true z "
                     "plus white noise (median ||T||inf of the stable ones), 20,000 samples, "
                     f"epsilon {eps['true']:g}.\n\n" + nt + "\n")
        print(nt, file=sys.stderr)
    if not a.skip_fig4:
        plot_fig4(rows, a.fixations, fig4_sensors, a.fig4_methods,
                  os.path.join(a.out, "fig4_sample_complexity.png"))
    for r in rows:
        for s, ang in r["angles"].items():
            out.append({"fixation": r["fixation"], "sensor": s, "method": r["method"], "samples": r["samples"],
                        "dataset": r["dataset"], "gamma": r["gamma"], "hinf_T": r["hinf_T"], "bound": r["bound"],
                        "max_angle_deg": ang, "table": "tab2" if r.get("tab2") else "fig4"})
    with open(os.path.join(a.out, "results.json"), "w") as fh:
        json.dump({"epsilon": eps, "rows": out,
                   "closed_loop_noise": [{k: v for k, v in r.items() if k != "key"} for r in closed],
                   "noise_study": [{k: v for k, v in r.items() if k != "key"} for r in noise_rows]}, fh, indent=1)
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
