"""What limits RGB perception (issue 32, item 1): reports/perception/rgb_study.{md,json,png}.

Three measurements, each on its own command's output:

- the renderer's information floor per l0 (cartpole_perception/information_floor.py): the RMSE
  that no estimator can beat because neighbouring poses give the same image, beside the
  shipped RGB models' RMSE (reports/perception/results.json);
- the one-change rows of the perception ablation on RGB (reports/perception/ablation.jsonl,
  written by scripts/perception_ablation.py): every change of the shipped recipe trained on
  the same dataset for the same epochs, and the same recipe on more data or more epochs;
- the error map over (h, theta) of the study's base and of its best change, on 2,000 fresh
  poses (cartpole_perception/evaluation.fresh_poses), from the ablation's models.

The conclusion's two sentences are generated from the numbers. scripts/rgb_study.py is the
command line; no ROS.
"""
from __future__ import annotations

import json
import os

import numpy as np

from cartpole_perception.ablation import SHIPPED

BASE = "roi_batch32_onecycle_3e-3"  # the shipped recipe in the ablation's names
# the study's one-change variants of BASE (cartpole_perception/ablation.py's VARIANTS); the
# ablation's other variants change its own base (batch 64, cosine), not the shipped recipe
CHANGES = ("shipped_luma", "shipped_bn", "shipped_wide", "shipped_huber", "shipped_lr1e-3", "shipped_photometric",
           "shipped_bn_huber")
EVAL_POSES = 2000


def rgb_rows(ablation_rows: list[dict], fixation_m: float) -> list[dict]:
    """The ablation's RGB rows at l0 = fixation_m, sorted by (images, epochs, test RMSE)."""
    rows = [r for r in ablation_rows if r["modality"] == "rgb" and abs(r["fixation"] - fixation_m) < 1e-9]
    return sorted(rows, key=lambda r: (r["images"], r["epochs"], r["test_rmse_mm"]))


def one_change_groups(rows: list[dict]) -> list[dict]:
    """Per (images, epochs) group holding the base: the base's RMSE and each study change's
    (CHANGES), with its ratio to the base (< 1: the change helps)."""
    groups = []
    for images, epochs in sorted({(r["images"], r["epochs"]) for r in rows}):
        g = [r for r in rows if (r["images"], r["epochs"]) == (images, epochs)]
        base = next((r for r in g if r["variant"] == BASE), None)
        if base is None:
            continue
        changes = [{"variant": r["variant"], "changes": {k: v for k, v in r["changes"].items() if SHIPPED.get(k) != v},
                    "test_rmse_mm": r["test_rmse_mm"],
                    "ratio": r["test_rmse_mm"] / base["test_rmse_mm"], "train_time_s": r["train_time_s"]}
                   for r in g if r["variant"] in CHANGES]
        groups.append({"images": images, "epochs": epochs, "base_rmse_mm": base["test_rmse_mm"],
                       "base_train_time_s": base["train_time_s"],
                       "changes": sorted(changes, key=lambda c: c["ratio"])})
    return groups


def budget_axis(rows: list[dict]) -> list[dict]:
    """The base recipe's RMSE against its budget (images x epochs), smallest budget first."""
    base = [r for r in rows if r["variant"] == BASE]
    return [{"images": r["images"], "epochs": r["epochs"], "image_passes": int(0.8 * r["images"]) * r["epochs"],
             "test_rmse_mm": r["test_rmse_mm"], "train_time_s": r["train_time_s"]}
            for r in sorted(base, key=lambda r: (r["images"] * r["epochs"], r["images"]))]


def largest_study(groups: list[dict]) -> dict:
    """The one-change group of the largest budget that has changes (else the largest)."""
    with_changes = [g for g in groups if g["changes"]] or groups
    return max(with_changes, key=lambda g: g["images"] * g["epochs"])


def conclusion(floors: list[dict], shipped: dict[float, float], groups: list[dict], budget: list[dict]) -> str:
    """Two sentences from the numbers: the floor against the shipped error, then what the
    one-change rows and the budget axis say."""
    f = {r["fixation_m"]: r["rmse_floor_mm"] for r in floors}
    both = [l0 for l0 in sorted(f, reverse=True) if l0 in shipped]
    first = ("The renderer's own floor (identical images over an interval of z) is "
             + ", ".join(f"{f[l0]:.2f} mm at l0 = {l0:.1f}" for l0 in both)
             + ", against the shipped models' "
             + ", ".join(f"{shipped[l0]:.2f}" for l0 in both)
             + " mm: the images hold far more than the CNN reads from them, so the network and its training, "
               "not the camera, limit RGB today.")
    if not groups:
        return first + " No one-change rows yet."
    g = largest_study(groups)
    best = g["changes"][0] if g["changes"] else None
    second = f"At {g['images']:,} images x {g['epochs']} epochs the base recipe reaches {g['base_rmse_mm']:.2f} mm"
    if best is not None and best["ratio"] < 0.9:
        second += f"; the best single change is {best['variant']} ({best['test_rmse_mm']:.2f} mm, x{best['ratio']:.2f})"
    elif best is not None:
        second += f"; no single change of the network, input or loss helps by 10% (best {best['variant']}, x{best['ratio']:.2f})"
    if len(budget) >= 2:
        lo, hi = budget[0], budget[-1]
        second += (f", while the budget alone takes it from {lo['test_rmse_mm']:.2f} mm "
                   f"({lo['images']:,} x {lo['epochs']}) to {hi['test_rmse_mm']:.2f} mm ({hi['images']:,} x {hi['epochs']})")
    return first + " " + second + "."


def error_maps(model_files: dict[str, str], fixation_m: float, poses: int = EVAL_POSES) -> dict[str, dict]:
    """name -> fresh_poses of the RGB model at model_files[name] (lists, for JSON)."""
    from cartpole_perception.estimator import FixationEstimator
    from cartpole_perception.evaluation import fresh_poses

    out = {}
    for name, path in model_files.items():
        p = fresh_poses(FixationEstimator("rgb", fixation_m, model_file=path), poses)
        out[name] = {k: np.asarray(v).tolist() for k, v in p.items() if k != "infer_s"}
    return out


def plot_maps(maps: dict[str, dict], fixation_m: float, path: str) -> None:
    """rgb_study.png: the mean error per (h, theta) bin of each model in maps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cartpole_sim.experiments.perception_figures import error_panel

    fig, axes = plt.subplots(1, len(maps), figsize=(3.6 * len(maps), 3.0), squeeze=False, constrained_layout=True)
    for ax, (name, p) in zip(axes[0], maps.items()):
        e = np.asarray(p["z_hat"]) - np.asarray(p["z"])
        error_panel(fig, ax, p, f"{name}: RMSE {1e3 * float(np.sqrt(np.mean(e ** 2))):.2f} mm")
    fig.suptitle(f"RGB error z_hat - z over the pose, l0 = {fixation_m:.1f} ({EVAL_POSES} fresh poses)")
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_report(out_dir: str, command: str, floors: list[dict], shipped: dict[float, float], rows: list[dict],
                 fixation_m: float, maps: dict[str, dict] | None) -> dict:
    """rgb_study.{md,json} (and .png where maps are given); returns the JSON."""
    groups, budget = one_change_groups(rows), budget_axis(rows)
    text = conclusion(floors, shipped, groups, budget)
    lines = [f"# What limits RGB perception (issue 32)\n", f"Written by `{command}`.\n", "## Conclusion\n", text + "\n",
             "## The renderer's floor\n",
             "Lines of cart positions h over +-0.6 m at 0.5 mm steps, each at a random pole angle; a run of "
             "identical RGB images spans an interval of z that no estimator can resolve "
             "(cartpole_perception/information_floor.py). Shipped: the shipped models on 2,000 fresh poses "
             "(reports/perception/table.md).\n",
             "| l0 | lines | renders | runs | mean run mm | floor RMSE mm | floor max mm | shipped RMSE mm |",
             "|---|---|---|---|---|---|---|---|"]
    for r in sorted(floors, key=lambda r: -r["fixation_m"]):
        s = shipped.get(r["fixation_m"])
        lines.append(f"| {r['fixation_m']:.1f} | {r['lines']} | {r['renders']:,} | {r['runs']:,} | {r['mean_run_mm']:.2f} | "
                     f"{r['rmse_floor_mm']:.2f} | {r['max_floor_mm']:.1f} | {'-' if s is None else format(s, '.2f')} |")
    lines += ["", f"## One change at a time (l0 = {fixation_m:.1f})\n",
              f"Each row changes one thing of the shipped recipe ({BASE}: ROI network, batch 32, one-cycle "
              "3e-3) and trains on the same dataset (80/10/10 split) for the same epochs; test RMSE on the "
              "dataset's held-out tenth (scripts/perception_ablation.py, reports/perception/ablation.md). "
              "ratio < 1: the change helps; train s is the wall time as measured, which depends on what else "
              "the two cores ran.\n"]
    for g in (g for g in groups if g["changes"]):
        lines += [f"{g['images']:,} images x {g['epochs']} epochs: base {g['base_rmse_mm']:.2f} mm "
                  f"({g['base_train_time_s']:.0f} s)\n", "| variant | change | test RMSE mm | ratio | train s |",
                  "|---|---|---|---|---|"]
        lines += [f"| {c['variant']} | {json.dumps(c['changes'])} | {c['test_rmse_mm']:.2f} | {c['ratio']:.2f} | "
                  f"{c['train_time_s']:.0f} |" for c in g["changes"]]
        lines.append("")
    if budget:
        lines += ["## The budget alone (base recipe)\n", "| images | epochs | image passes | test RMSE mm | train s |",
                  "|---|---|---|---|---|"]
        lines += [f"| {b['images']:,} | {b['epochs']} | {b['image_passes']:,} | {b['test_rmse_mm']:.2f} | "
                  f"{b['train_time_s']:.0f} |" for b in budget]
        lines.append("")
    if maps:
        plot_maps(maps, fixation_m, os.path.join(out_dir, "rgb_study.png"))
        lines += ["## Where the errors sit\n", "![error maps](rgb_study.png)\n",
                  "Mean error per (h, theta) bin of the base and of the best change of the largest budget, "
                  f"on {EVAL_POSES} fresh poses; the shipped models' maps are in error_maps.png.\n"]
    out = {"conclusion": text, "floors": floors, "shipped_rmse_mm": {f"{k:.1f}": v for k, v in shipped.items()},
           "one_change": groups, "budget": budget}
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "rgb_study.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(out_dir, "rgb_study.json"), "w") as f:
        json.dump(out, f, indent=1)
    return out


def shipped_rmse(results_path: str) -> dict[float, float]:
    """l0 -> RMSE [mm] of the shipped RGB model, from reports/perception/results.json."""
    with open(results_path) as f:
        res = json.load(f)
    return {float(r["fixation"]): float(r["rmse_mm"]) for r in res if r["modality"] == "rgb"}


def run(out_dir: str, command: str, fixations: list[float], lines: int, fixation_m: float,
        ablation_store: str, work_dir: str, maps: bool = True) -> dict:
    """Everything scripts/rgb_study.py reports. The floors are cached in OUT/rgb_floor.jsonl
    by (l0, lines)."""
    from cartpole_perception.ablation import AblationSpec, load_rows, model_file
    from cartpole_perception.information_floor import information_floor

    cache = os.path.join(out_dir, "rgb_floor.jsonl")
    have = {}
    if os.path.exists(cache):
        with open(cache) as f:
            for line in f:
                r = json.loads(line)
                have[(r["fixation_m"], r["lines"])] = r
    floors = []
    for l0 in fixations:
        r = have.get((float(l0), lines))
        if r is None:
            r = information_floor(float(l0), lines=lines, step_m=0.0005)
            with open(cache, "a") as f:
                f.write(json.dumps(r) + "\n")
        floors.append(r)
    rows = rgb_rows(list(load_rows(ablation_store).values()), fixation_m)
    shipped = shipped_rmse(os.path.join(out_dir, "results.json"))
    model_maps = None
    groups = one_change_groups(rows)
    if maps and groups:
        g = largest_study(groups)
        names = [BASE] + ([g["changes"][0]["variant"]] if g["changes"] else [])
        spec = AblationSpec(fixation_m=fixation_m, modality="rgb", images=g["images"], epochs=g["epochs"])
        files = {n: model_file(work_dir, spec, n) for n in names}
        files = {n: p for n, p in files.items() if os.path.exists(p)}
        model_maps = error_maps(files, fixation_m) if files else None
    return write_report(out_dir, command, floors, shipped, rows, fixation_m, model_maps)
