#!/usr/bin/env python3
"""Identify linear models of the cartpole from recorded bags (paper Sec. 3.2, Appendix B).

Methods: fullstate (least squares for (A, B) from the full state, C = [1, 0, l0, 0]), arxhk
(ARX p = 10, Ho-Kalman n = 4; --arxhk-variant okid or appendix_b) and n4sid (CVA weighting,
horizon 10). Each dataset is a random set of whole trajectories holding exactly --samples
samples (paper budgets: 100, 1,000, 5,000, 10,000, 15,000, 20,000), drawn with seed --seed +
dataset index. Models are written as JSON to
OUT/<method>_<sensor-or-bag>_l0_<l0>_s<samples>_d<k>.json (method arxhk-appendix_b for that
variant) with their provenance; the poles and zeros are printed beside the analytic ones of
the ZOH linearization of --pole-model (default: the plant the bags' cell names,
<sensor>_l0_<l0>_rod for the uniform rod). The last stdout line is a JSON list of the models.

Example:
  python scripts/identify.py --bags bags/sysid/true_l0_1.00 --fixation 1.0 --method arxhk --samples 20000
  python scripts/identify.py --bags bags/sysid/true_l0_0.70_rod --fixation 0.7 --method n4sid
"""
from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Copies of the package's constants (test/test_scripts_cli.py checks each against its source); the
# package is imported after parsing, so that --help needs neither python-control nor torch.
METHODS = ("fullstate", "arxhk", "n4sid")  # cartpole_control.synthesis.design.METHODS
VARIANTS = ("okid", "appendix_b", "integrators")  # cartpole_control.sysid.arxhk.VARIANTS; the first is the default
POLE_MODELS = ("point_mass", "uniform_rod")  # cartpole_sim.plant.model.POLE_MODELS


def bag_cell(path: str) -> tuple[str, str | None]:
    """(sensor or bag name, pole model or None) from a collect_sysid.py cell directory's name."""
    from cartpole_sim.cells import parse_cell_name

    name = os.path.basename(os.path.normpath(path))
    try:
        sensor, _, pole = parse_cell_name(name)
        return sensor, pole
    except ValueError:
        return name.split("_l0_")[0], None


def fmt(roots) -> str:
    return " ".join(f"{complex(r).real:+.4f}{complex(r).imag:+.4f}j" if abs(complex(r).imag) > 1e-9
                    else f"{complex(r).real:+.4f}" for r in roots)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bags", nargs="+", required=True, help="bag directories or collect_sysid.py cells")
    ap.add_argument("--fixation", type=float, required=True, help="l0 of the recording [m]")
    ap.add_argument("--method", choices=METHODS, default="arxhk", help="identification method (default: arxhk)")
    ap.add_argument("--samples", type=int, nargs="+", default=[20000], help="sample budgets")
    ap.add_argument("--datasets", type=int, default=1, help="random datasets per budget (paper: 7)")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default=None,
                    help="the plant of the analytic poles and zeros (default: the one the bags' cell names)")
    ap.add_argument("--seed", type=int, default=0,
                    help="dataset k's trajectories are drawn with seed --seed + k (default: 0)")
    ap.add_argument("--arxhk-variant", choices=VARIANTS, default=VARIANTS[0],
                    help="ARXHK's route (cartpole_control/sysid/arxhk.py): okid, the plant's Markov "
                         "parameters, or appendix_b, the paper's appendix as written (default: %(default)s)")
    ap.add_argument("--out", default=os.path.join(ROOT, "data", "sysid_models"),
                    help="where the models' JSON files go (default: data/sysid_models)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if any(s < 1 for s in a.samples) or a.datasets < 1:
        ap.error("--samples and --datasets must be >= 1")
    import numpy as np

    from cartpole_control.synthesis.design import identify
    from cartpole_control.synthesis.limits import poles_and_zeros
    from cartpole_control.sysid.trajectories import from_bags, total_samples
    from cartpole_sim.cells import cell_name
    from cartpole_sim.plant.model import CartpoleParams

    try:
        trajs = from_bags(a.bags)
    except FileNotFoundError as e:
        ap.error(str(e))
    have = total_samples(trajs)
    print(f"{len(trajs)} trajectories, {have} samples from {a.bags}", file=sys.stderr)
    tag, named = bag_cell(a.bags[0])
    if a.pole_model and named and a.pole_model != named:
        ap.error(f"--pole-model {a.pole_model}, but {a.bags[0]} was recorded on the {named} plant")
    pole = a.pole_model or named or "point_mass"
    poles, zeros = poles_and_zeros(a.fixation, CartpoleParams(pole_model=pole))
    print(f"analytic ZOH ({pole}): poles {fmt(poles)} | zeros {fmt(zeros)}", file=sys.stderr)
    os.makedirs(a.out, exist_ok=True)
    tag = cell_name(tag, a.fixation, pole)
    out = []
    for samples in a.samples:
        if samples > have:
            ap.error(f"--samples {samples} exceeds the {have} samples recorded")
        for k in range(a.datasets):
            m = identify(trajs, a.method, a.fixation, samples, a.seed + k, a.arxhk_variant)
            m.provenance["bags"] = [os.path.relpath(b, ROOT) for b in a.bags]
            m.provenance["pole_model"] = pole
            name = a.method if a.method != "arxhk" or a.arxhk_variant == VARIANTS[0] else f"arxhk-{a.arxhk_variant}"
            path = os.path.join(a.out, f"{name}_{tag}_s{samples}_d{k}.json")
            m.save(path)
            print(f"{a.method} {samples:>6} samples d{k}: poles {fmt(m.poles())} | zeros {fmt(m.zeros())}",
                  file=sys.stderr)
            out.append({"path": path, "method": a.method, "fixation": a.fixation, "pole_model": pole,
                        "samples": samples,
                        "dataset": k, "poles": [[float(np.real(p)), float(np.imag(p))] for p in m.poles()],
                        "zeros": [[float(np.real(q)), float(np.imag(q))] for q in m.zeros()]})
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
