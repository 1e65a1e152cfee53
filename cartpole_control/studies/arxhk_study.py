"""Why ARXHK + H-infinity fails on this plant: one change at a time from the shipped pipeline.

Issue 31, item 2 (scripts/arxhk_study.py; reports/control/arxhk_study.md). The baseline is the
shipped pipeline: ``arxhk.fit`` with its defaults (variant "okid", p = 10, n = 4, K = 100
Markov parameters, data scaled, no ridge) on 20,000 samples of the cell's recorded bags, and
the H-infinity synthesis with the observation's shipped weights (controllers/epsilon.json).
Each entry of CHANGES alters exactly one of these. Per change, cell and dataset it measures:

- ``pole``: the identified unstable pole, and ``zero``: the identified zero nearest the true
  right-half-plane zero (l0 < 1), beside the ZOH linearization's (Sec. 2, Theorem 1);
- ``delta``: the model's multiplicative error Delta(w) = (G^ - G) / G on the unit circle
  (G the ZOH linearization, G^ the model), its maximum over 1e-3..1 rad/sample, and
  ``delta_T``: max |Delta| |T^| over 1e-3..pi, with T^ = G^ K / (1 - G^ K) the design's
  complementary sensitivity on its own model. |Delta T^| < 1 at every frequency (with as many
  unstable poles in G^ as in G) is the small-gain condition under which the controller
  designed on G^ stabilizes G; above 1 it may not;
- ``stable``: internal stability of the controller with G, ``rho_true`` the closed loop's
  spectral radius (how unstable), ``hinf_T`` ||T||inf there, and
  ``reward``: the mean reward in-process with the cell's own perception (the real renderer
  and CNN for image cells, design.score), over EPISODES episodes of seed design.EVAL_SEED.

Two changes are diagnostics, not candidate pipelines, and say so in their labels: "physical
coordinates" writes the identified model in the true plant's state coordinates
(T = O^-1 O^, with O the true linearization's observability matrix), which only the sim can
know; "on h + l0 theta" fits the output without the sin of z = h + l0 sin(theta), computed
from the recorded states.

Every row is cached (result_cache) under this module's code, the design and loop code, the
cell's data and its CNN, so the study resumes where it was killed.

Why one module of about 350 lines: it is a table of one-change rows, each a few lines over the
same identify, design and check path, which read best side by side.
"""
from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import control
import numpy as np
from tqdm import tqdm

from cartpole_perception.estimator import FixationEstimator
from cartpole_sim.plant.model import CartpoleParams

from cartpole_sim.result_store import REPO_ROOT

from cartpole_control.sysid.cell_data import SYSID_ROOT, CellData, load_cell, require_cells
from cartpole_control.synthesis.design import design, score
from cartpole_control.studies.design_rows import DESIGN_SOURCES, LOOP_SOURCES, perception_digest
from cartpole_control.synthesis.hinf_synthesis import PAPER_EPSILON, closed_loop
from cartpole_control.synthesis.limits import discrete_plant, poles_and_zeros
from cartpole_control.studies.result_cache import CACHE_DIR, ResultCache, cache_key, combine, source_digest
from cartpole_control.sysid import arxhk
from cartpole_control.sysid.linear_model import LinearModel
from cartpole_control.sysid.trajectories import Trajectory, take_budget
from cartpole_control.synthesis.weight_selection import chosen_weights

STUDY_SOURCES = DESIGN_SOURCES + LOOP_SOURCES + ("cartpole_control/studies/arxhk_study.py",)
FREQUENCIES = np.geomspace(1e-3, np.pi, 800)  # rad/sample
DELTA_BAND = 1.0  # rad/sample (8 Hz at 50 Hz): where |Delta| is reported
EPISODES = 10
SAMPLES = 20000


@dataclass(frozen=True)
class Change:
    """One setting of the pipeline: the ARXHK options, the data and the weights."""

    label: str
    fit: dict = field(default_factory=dict)  # arxhk.fit keyword arguments
    samples: int | None = SAMPLES  # None: all the cell's samples
    max_angle_deg: float | None = None  # cut each trajectory at the first |theta| above it
    weights: str = "shipped"  # "shipped" (epsilon.json) or "paper" (Appendix E epsilon, nu = 1)
    noise_weight: float | None = None  # overrides nu
    coordinates: str = "identified"  # or "physical" (diagnostic)
    output: str = "z"  # or "linear" (diagnostic: h + l0 theta from the states)


CHANGES: tuple[Change, ...] = (
    Change("baseline (the shipped pipeline)"),
    Change("variant: appendix_b", {"variant": "appendix_b"}),
    Change("variant: appendix_b, raw units (as the paper's code)", {"variant": "appendix_b", "scale": False}),
    Change("p = 5", {"p": 5}),
    Change("p = 20", {"p": 20}),
    Change("p = 40", {"p": 40}),
    Change("n = 5", {"n": 5}),
    Change("n = 6", {"n": 6}),
    Change("Hankel horizon K = 20", {"markov": 20}),
    Change("Hankel horizon K = 50", {"markov": 50}),
    Change("Hankel horizon K = 200", {"markov": 200}),
    Change("no data scaling", {"scale": False}),
    Change("ridge 1e-2", {"ridge": 1e-2}),
    Change("ridge 1", {"ridge": 1.0}),
    Change("1,000 samples", samples=1000),
    Change("5,000 samples", samples=5000),
    Change("all samples", samples=None),
    Change("stop at 10 deg", max_angle_deg=10.0),
    Change("stop at 5 deg", max_angle_deg=5.0),
    Change("paper's weights (Appendix E epsilon, nu = 1)", weights="paper"),
    Change("nu = 1", noise_weight=1.0),
    Change("diagnostic: physical coordinates", coordinates="physical"),
    Change("diagnostic: on h + l0 theta", output="linear"),
)


def truncate(trajs: Sequence[Trajectory], max_angle_deg: float) -> list[Trajectory]:
    """Each trajectory up to its first frame with |theta| > max_angle_deg (that frame kept as
    the last, without an answer): the Sec. 3.2 stopping rule at a smaller angle."""
    limit = np.deg2rad(max_angle_deg)
    out = []
    for t in trajs:
        over = np.flatnonzero(np.abs(t.state[:, 2]) > limit)
        if over.size == 0:
            out.append(t)
            continue
        k = int(over[0])
        u = t.u[:k + 1].copy()
        u[-1] = np.nan
        out.append(Trajectory(t.state[:k + 1], t.z[:k + 1], u))
    return [t for t in out if len(t.z) > 1]


def linear_output(trajs: Sequence[Trajectory], fixation_m: float) -> list[Trajectory]:
    """z replaced by h + l0 theta [m] from the recorded states (the output without its sin)."""
    return [Trajectory(t.state, t.state[:, 0] + fixation_m * t.state[:, 2], t.u) for t in trajs]


def physical_coordinates(model: LinearModel, true_plant: control.StateSpace) -> LinearModel:
    """The model in the true plant's state coordinates: x = T x^ with T = O^-1 O^ (n = 4)."""
    A, C = np.asarray(true_plant.A), np.asarray(true_plant.C)
    n = A.shape[0]
    if model.A.shape[0] != n:
        raise ValueError(f"physical coordinates need a model of order {n}, got {model.A.shape[0]}")
    O = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])
    Oh = np.vstack([model.C @ np.linalg.matrix_power(model.A, k) for k in range(n)])
    T = np.linalg.solve(O, Oh)
    Ti = np.linalg.inv(T)
    return LinearModel(T @ model.A @ Ti, T @ model.B, model.C @ Ti, model.dt_s, model.method,
                       {**model.provenance, "coordinates": "physical"})


def frequency_response(sys: control.StateSpace, w: np.ndarray = FREQUENCIES) -> np.ndarray:
    """The SISO response at e^{jw} [output unit per input unit]."""
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    return np.array([(C @ np.linalg.solve(z * np.eye(n) - A, B) + D).item() for z in np.exp(1j * w)])


def robustness(model: LinearModel, K: control.StateSpace, true_plant: control.StateSpace,
               w: np.ndarray = FREQUENCIES) -> dict:
    """The model error against the design's loop on w [rad/sample]:

    delta    max |(G^ - G) / G| over w <= DELTA_BAND (G has a zero at z = -1 at l0 = 1.0, where
             the relative error is unbounded and no controller acts);
    delta_T  max |(G^ - G) K / (1 - G^ K)| over all of w: |Delta T^| written without the
             division by G, finite at G's zeros;
    rho_true the spectral radius of the closed loop with G (above 1: unstable; 1 + 1e-4 doubles
             in about 7,000 steps, longer than a 500-step episode)."""
    G, Gh, Kw = frequency_response(true_plant, w), frequency_response(model.ss(), w), frequency_response(K, w)
    band = w <= DELTA_BAND
    delta = np.abs((Gh - G)[band] / G[band])
    delta_T = np.abs((Gh - G) * Kw / (1 - Gh * Kw))
    cl = closed_loop(true_plant, K)
    return {"delta": float(delta.max()), "delta_T": float(delta_T.max()),
            "delta_T_w": float(w[int(np.argmax(delta_T))]),
            "rho_true": float(np.max(np.abs(np.linalg.eigvals(np.asarray(cl.A, float))))),
            "unstable_poles_model": int(np.sum(np.abs(model.poles()) > 1 + 1e-9)),
            "unstable_poles_true": int(np.sum(np.abs(np.linalg.eigvals(np.asarray(true_plant.A))) > 1 + 1e-9))}


def nearest(values: np.ndarray, target: complex) -> complex:
    values = np.asarray(values, complex)
    return complex(values[np.argmin(np.abs(values - target))]) if values.size else complex("nan")


def weights(change: Change, sensor: str, shipped: tuple[dict, dict]) -> tuple[float, float]:
    """(epsilon, nu) of the change for the observation `sensor`."""
    eps, nu = (PAPER_EPSILON[sensor], 1.0) if change.weights == "paper" else (shipped[0][sensor], shipped[1][sensor])
    return eps, (change.noise_weight if change.noise_weight is not None else nu)


def study_row(cache: ResultCache, cell: CellData, sensor: str, fixation_m: float, change: Change, dataset: int,
              shipped: tuple[dict, dict], estimator: Callable[[], FixationEstimator],
              episodes: int = EPISODES, params: CartpoleParams = CartpoleParams()) -> dict:
    """One (cell, change, dataset) row, cached; `estimator` makes the cell's perception."""
    eps, nu = weights(change, sensor, shipped)
    what = (f"arxhk_study|{params.pole_model}|{sensor}|{fixation_m:.2f}|{change!r}|{dataset}"
            f"|eps{eps:g}|nu{nu:g}|ep{episodes}")
    key = cache_key(what, source_digest(STUDY_SOURCES), combine(cell.digest, *perception_digest([sensor], fixation_m)))
    row = cache.get(key)
    if row is not None:
        return row
    truth = discrete_plant(fixation_m, params, "zoh")
    true_poles, true_zeros = poles_and_zeros(fixation_m, params, "zoh")
    pu = float(max(true_poles.real))
    rhp = [q for q in true_zeros if abs(q) > 1 and q.real > 0]
    data = cell.trajs
    if change.max_angle_deg is not None:
        data = truncate(data, change.max_angle_deg)
    if change.output == "linear":
        data = linear_output(data, fixation_m)
    rng = np.random.default_rng(dataset)
    if change.samples is not None:
        data = take_budget(data, min(change.samples, sum(t.samples for t in data)), rng)
    row = {"key": key, "sensor": sensor, "fixation": fixation_m, "pole_model": params.pole_model,
           "change": change.label, "dataset": dataset, "epsilon": eps, "noise_weight": nu,
           "samples": int(sum(t.samples for t in data)), "true_pole": pu,
           "true_zero": float(rhp[0].real) if rhp else None}
    model = arxhk.fit(data, **change.fit)
    if change.coordinates == "physical":
        model = physical_coordinates(model, truth)
    up = nearest(model.poles(), pu)
    row.update({"pole": [up.real, up.imag], "poles": [[p.real, p.imag] for p in model.poles()],
                "zero": ([nearest(model.zeros(), rhp[0]).real, nearest(model.zeros(), rhp[0]).imag]
                         if rhp else None)})
    try:
        d, rec = design(model, eps, fixation_m, params, noise_weight=nu)
    except RuntimeError as e:
        return cache.put({**row, "stable": False, "hinf_T": None, "gamma": None, "reward": 0.0, "error": str(e)})
    row.update({"stable": rec["stable_with_true"], "stable_with_model": rec["stable_with_model"],
                "hinf_T": rec["hinf_T"] if rec["stable_with_true"] else None, "gamma": rec["gamma"],
                "bound": rec["bound"], **robustness(model, d.K, truth)})
    row["reward"] = score(d.K, fixation_m, sensor, episodes, estimator=estimator(), params=params)["mean_reward"]
    return cache.put(row)


def _fmt(x, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


def study_table(rows: Sequence[dict], changes: Sequence[Change] = CHANGES) -> str:
    """Markdown: per cell, one line per change with the medians over its datasets."""
    lines = []
    cells = sorted({(r["sensor"], r["fixation"]) for r in rows}, key=lambda c: (c[0] != "true", c[0], -c[1]))
    for sensor, f in cells:
        cell_rows = [r for r in rows if r["sensor"] == sensor and r["fixation"] == f]
        r0 = cell_rows[0]
        zero = f", RHP zero {r0['true_zero']:.3f}" if r0["true_zero"] else ""
        lines += ["", f"**{sensor} z, l0 = {f:.1f}** (true unstable pole {r0['true_pole']:.3f}{zero})", "",
                  "| change | stable | closed-loop radius | unstable pole | RHP zero | max abs Delta | "
                  "max abs Delta T^ | T inf (true) | reward |", "|---|---|---|---|---|---|---|---|---|"]
        for c in changes:
            rs = [r for r in cell_rows if r["change"] == c.label]
            if not rs:
                continue
            med = lambda k: float(np.median([r[k] for r in rs if r.get(k) is not None])) \
                if any(r.get(k) is not None for r in rs) else None  # noqa: E731
            pole = float(np.median([r["pole"][0] for r in rs]))
            zero = float(np.median([r["zero"][0] for r in rs])) if rs[0]["zero"] else None
            lines.append(f"| {c.label} | {sum(bool(r['stable']) for r in rs)}/{len(rs)} | "
                         f"{_fmt(med('rho_true'), '.5f')} | {pole:.3f} | "
                         f"{_fmt(zero, '.3f')} | {_fmt(med('delta'), '.3g')} | {_fmt(med('delta_T'), '.3g')} | "
                         f"{_fmt(med('hinf_T'), '.2f')} | {_fmt(med('reward'), '.0f')} |")
    return "\n".join(lines)


def study_figure(rows: Sequence[dict], path: str, changes: Sequence[Change] = CHANGES) -> None:
    """Per change (rows) and cell (colours): the closed loop's spectral radius with the true
    linearization, every dataset a dot, the median a bar; right of 1 is unstable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted({(r["sensor"], r["fixation"]) for r in rows}, key=lambda c: (c[0] != "true", c[0], -c[1]))
    labels = [c.label for c in changes if any(r["change"] == c.label for r in rows)]
    fig, ax = plt.subplots(figsize=(9.0, 0.32 * len(labels) + 1.4))
    for j, (sensor, f) in enumerate(cells):
        for i, label in enumerate(labels):
            rho = [r["rho_true"] for r in rows if (r["sensor"], r["fixation"]) == (sensor, f)
                   and r["change"] == label and r.get("rho_true") is not None]
            if not rho:
                continue
            y = i + 0.25 * (j - (len(cells) - 1) / 2)
            ax.scatter(np.clip(rho, 0.9, 1.1), [y] * len(rho), s=10, color=f"C{j}", alpha=0.6,
                       label=f"{sensor} z, l0 {f:.1f}" if i == 0 else None)
            ax.plot([np.clip(np.median(rho), 0.9, 1.1)] * 2, [y - 0.1, y + 0.1], color=f"C{j}", lw=2)
    ax.axvline(1.0, color="k", lw=0.8, ls="--")
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0.9, 1.1)
    ax.set_xlabel("closed loop's spectral radius with the true linearization (clipped to 0.9-1.1)", fontsize=8)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("ARXHK + H-infinity, one change at a time: left of 1 is stable", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def study_document(rows: Sequence[dict], datasets: int, episodes: int, command: str, conclusion: str = "") -> str:
    """arxhk_study.md: what was measured, the conclusion (written from the table), the table."""
    head = ("# ARXHK + H-infinity, one change at a time\n\n"
            f"`{command}`. Per cell and change: {datasets} random datasets (seeds 0..{datasets - 1}); "
            "medians over them. *stable*: designs internally stable with the true ZOH linearization. "
            "*closed-loop radius*: the largest |eigenvalue| of the loop with G (above 1: unstable). "
            "*unstable pole*, *RHP zero*: the identified ones nearest the linearization's. "
            "*Delta* = (G^ - G) / G, the model's multiplicative error on the unit circle; *Delta T^*: "
            "times the design's complementary sensitivity on its model (small gain: below 1 at every "
            "frequency, with as many unstable poles, suffices for stability with G). *T inf*: "
            "||T||inf with G of the stable ones. *reward*: mean over "
            f"{episodes} episodes in-process with the cell's own perception (seed 12345). The baseline is "
            "the shipped pipeline; every other line changes one thing (cartpole_control/studies/arxhk_study.py). "
            "Figure: arxhk_study.png.\n")
    body = f"\n## Conclusion\n\n{conclusion.strip()}\n" if conclusion.strip() else ""
    return head + body + "\n## Table\n" + study_table(rows) + "\n"


@dataclass
class StudyPlan:
    """What scripts/arxhk_study.py was asked for."""

    cells: Sequence[tuple[str, float]] = (("true", 1.0), ("true", 0.8), ("depth", 1.0))
    datasets: int = 3
    episodes: int = EPISODES
    changes: Sequence[Change] = CHANGES
    bags_root: str = SYSID_ROOT
    out: str = os.path.join(REPO_ROOT, "reports", "control")
    cache: str = os.path.join(CACHE_DIR, "arxhk_study.jsonl")
    command: str = "python scripts/arxhk_study.py"


CONCLUSION_FILE = "arxhk_study_conclusion.md"  # beside the report: written from its table, kept across runs


def run_study(plan: StudyPlan, progress=tqdm) -> list[dict]:
    """Every (cell, change, dataset) row (cached), then arxhk_study.{md,json,png} in plan.out.
    cell_data.MissingData before anything is computed if a cell's bags are absent."""
    require_cells(plan.bags_root, list(plan.cells))
    shipped = chosen_weights()
    cache = ResultCache(plan.cache)
    rows = []
    jobs = [(s, f, c, k) for s, f in plan.cells for c in plan.changes for k in range(plan.datasets)]
    estimators: dict[tuple[str, float], FixationEstimator] = {}
    for sensor, f, change, k in progress(jobs, desc="arxhk study", unit="design"):
        cell = load_cell(plan.bags_root, sensor, f)

        def estimator(sensor=sensor, f=f) -> FixationEstimator:
            if (sensor, f) not in estimators:
                estimators[(sensor, f)] = FixationEstimator(sensor, f)
            return estimators[(sensor, f)]

        rows.append(study_row(cache, cell, sensor, f, change, k, shipped, estimator, plan.episodes))
    os.makedirs(plan.out, exist_ok=True)
    conclusion_path = os.path.join(plan.out, CONCLUSION_FILE)
    conclusion = open(conclusion_path).read() if os.path.exists(conclusion_path) else ""
    with open(os.path.join(plan.out, "arxhk_study.md"), "w") as fh:
        fh.write(study_document(rows, plan.datasets, plan.episodes, plan.command, conclusion))
    with open(os.path.join(plan.out, "arxhk_study.json"), "w") as fh:
        json.dump({"command": plan.command, "rows": [{k: v for k, v in r.items() if k != "key"} for r in rows]},
                  fh, indent=1)
    study_figure(rows, os.path.join(plan.out, "arxhk_study.png"))
    return rows
