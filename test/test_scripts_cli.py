"""The command line of scripts/*.py: --help answers without the heavy packages, every option
says what it does, and the constants a script copies from the package (so that its parser
needs no heavy import) agree with the package.

A script parses its arguments first and imports the package after ``parse_args`` (the pattern
of scripts/arxhk_candidates.py); its parser is ``build_parser()``. Where the parser needs a
package constant (choices, defaults) that only a heavy module holds, the script keeps a copy
with a comment naming the source, and COPIES below names it, so that the copy is checked.
"""
from __future__ import annotations

import argparse
import glob
import importlib
import importlib.util
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPTS = sorted(glob.glob(os.path.join(ROOT, "scripts", "*.py")))
NAMES = [os.path.splitext(os.path.basename(s))[0] for s in SCRIPTS]
# what --help must not import (each 0.3-10 s to import on a loaded 2-core machine)
HEAVY = ("torch", "control", "pybullet", "rclpy", "stable_baselines3", "matplotlib", "scipy", "ray", "gymnasium",
         "cv2", "slycot", "mcap")

# (script, its name, package module, the module's name): the script's copy of a package constant.
# A dict in the package is copied as the tuple of its keys, in order.
COPIES = [
    ("arxhk_candidates", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("basis_study", "BASES", "cartpole_control.studies.basis_study", "BASES"),
    ("bench", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("bench", "CONTROLLERS", "cartpole_sim.cells", "CONTROLLERS"),
    ("collect_sysid", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("collect_sysid", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
    ("conjecture", "ABLATIONS", "cartpole_control.studies.conjecture", "ABLATIONS"),
    ("conjecture", "FAMILIES", "cartpole_control.studies.shipped_controllers", "FAMILIES"),
    ("control_report", "SYSID_ROOT", "cartpole_control.sysid.cell_data", "SYSID_ROOT"),
    ("control_report", "IO_METHODS", "cartpole_control.studies.ident_check", "IO_METHODS"),
    ("control_report", "NOISE_SIGMAS_M", "cartpole_control.studies.noise_study", "NOISE_SIGMAS_M"),
    ("control_report", "CACHE_DIR", "cartpole_control.studies.result_cache", "CACHE_DIR"),
    ("control_report", "BUDGETS", "cartpole_control.studies.sample_complexity", "BUDGETS"),
    ("control_report", "WEIGHTS_FILE", "cartpole_control.synthesis.weight_selection", "WEIGHTS_FILE"),
    ("control_report", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("control_report", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
    ("identify", "METHODS", "cartpole_control.synthesis.design", "METHODS"),
    ("identify", "VARIANTS", "cartpole_control.sysid.arxhk", "VARIANTS"),
    ("identify", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
    ("limits", "DISCRETIZATIONS", "cartpole_control.synthesis.limits", "DISCRETIZATIONS"),
    ("limits", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
    ("live_bench", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("live_bench", "CONTROLLERS", "cartpole_sim.runtime.graph", "CONTROLLERS"),
    ("live_bench", "CLIENT_TOPICS", "cartpole_sim.experiments.live_bench", "CLIENT_TOPICS"),
    ("paper_fig4", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("paper_fig4", "BUDGETS", "cartpole_sim.experiments.paper_fig4", "BUDGETS"),
    ("paper_protocol", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("paper_protocol", "PIPELINES", "cartpole_sim.experiments.paper_protocol", "PIPELINES"),
    ("perception_ablation", "VARIANTS", "cartpole_perception.ablation", "VARIANTS"),
    ("plants_report", "CONTROLLERS", "cartpole_sim.cells", "CONTROLLERS"),
    ("plants_report", "FIXATIONS", "cartpole_sim.cells", "FIXATIONS"),
    ("plants_report", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("run_graph", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("run_graph", "CONTROLLERS", "cartpole_sim.runtime.graph", "CONTROLLERS"),
    ("run_graph", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
    ("sac_report", "POLICY_DIR", "cartpole_control.sac.policy", "POLICY_DIR"),
    ("sac_report", "REPORT_DIR", "cartpole_control.studies.sac_report", "REPORT_DIR"),
    ("sac_report", "ABLATION_DIR", "cartpole_control.studies.sac_report", "ABLATION_DIR"),
    ("sac_state_baseline", "OUT_DIR", "cartpole_control.sac.state_baseline", "OUT_DIR"),
    ("sweep", "CONTROLLERS", "cartpole_sim.cells", "SWEEP_CONTROLLERS"),
    ("sweep", "FIXATIONS", "cartpole_sim.cells", "FIXATIONS"),
    ("sweep", "SAC_RECIPES", "cartpole_sim.cells", "SAC_RECIPES"),
    ("sweep", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("sweep", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
    ("sweep", "BACKENDS", "cartpole_sim.experiments.sweep", "BACKENDS"),
    ("synthesize", "SYSID_ROOT", "cartpole_control.sysid.cell_data", "SYSID_ROOT"),
    ("synthesize", "METHODS", "cartpole_control.synthesis.design", "METHODS"),
    ("synthesize", "CONTROLLER_DIR", "cartpole_control.synthesis.hinf", "CONTROLLER_DIR"),
    ("synthesize", "VARIANTS", "cartpole_control.sysid.arxhk", "VARIANTS"),
    ("synthesize", "EPSILON_GRID", "cartpole_control.synthesis.weight_selection", "EPSILON_GRID"),
    ("synthesize", "NOISE_WEIGHT_GRID", "cartpole_control.synthesis.weight_selection", "NOISE_WEIGHT_GRID"),
    ("synthesize", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("synthesize", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
    ("design_mpc", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("design_mpc", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
    ("design_mpc", "Q_GRID", "cartpole_control.synthesis.mpc_design", "Q_GRID"),
    ("train_perception", "SPECS", "cartpole_perception.cnn", "SPECS"),
    ("train_perception", "SCHEDULES", "cartpole_perception.train", "SCHEDULES"),
    ("train_perception", "LOSSES", "cartpole_perception.train", "LOSSES"),
    ("train_sac", "DEFAULT_FORCES", "cartpole_control.sac.policy", "DEFAULT_FORCES"),
    ("train_sac", "POLICY_DIR", "cartpole_control.sac.policy", "POLICY_DIR"),
    ("train_sac", "DATA_DIR", "cartpole_control.sac.training", "DATA_DIR"),
    ("train_sac", "SENSORS", "cartpole_sim.cells", "SENSORS"),
    ("train_sac", "POLE_MODELS", "cartpole_sim.plant.model", "POLE_MODELS"),
]
# copies checked by their own tests below
SPECIAL = {("control_report", "DEFAULT_OUT"), ("train_perception", "DEFAULTS")}
# module-level upper-case names of the scripts that are not copies of the package's
OWN = {"ROOT", "CLIENT", "PAPER_WEIGHTS_FILE"}
# the scripts whose --fixations and --sensors are cartpole_sim.cells.add_cell_arguments(ap)'s
CELL_ARGUMENT_SCRIPTS = ("collect_sysid", "synthesize", "train_sac")


def load(name: str):
    """The script as a module, without running main()."""
    spec = importlib.util.spec_from_file_location(f"scripts_cli_{name}", os.path.join(ROOT, "scripts", name + ".py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def imported_modules(importtime_stderr: str) -> list[str]:
    """The module names of `python -X importtime`'s lines
    ('import time: self [us] | cumulative | imported package')."""
    return [line.rsplit("|", 1)[1].strip() for line in importtime_stderr.splitlines()
            if line.startswith("import time:") and line.count("|") >= 2]


def heavy_modules(names: list[str]) -> list[str]:
    return sorted({n for n in names for h in HEAVY if n == h or n.startswith(h + ".")})


def test_heavy_module_matching():
    lines = "\n".join(["import time: self [us] | cumulative | imported package",
                       "import time:       120 |        120 |   controlled",
                       "import time:       120 |        120 |   cartpole_control.synthesis.hinf",
                       "import time:       120 |        120 |     torch._C",
                       "import time:       120 |        120 | scipy"])
    assert heavy_modules(imported_modules(lines)) == ["scipy", "torch._C"]


def test_every_script_is_listed():
    assert len(SCRIPTS) >= 25 and "run_graph" in NAMES and "train_sac" in NAMES


@pytest.mark.parametrize("name", NAMES)
def test_help_answers_without_heavy_imports(name):
    p = subprocess.run([sys.executable, "-X", "importtime", os.path.join("scripts", name + ".py"), "--help"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.startswith("usage:") and "--help" in p.stdout, p.stdout[:500]
    modules = imported_modules(p.stderr)
    assert "argparse" in modules  # the importtime lines were read
    assert heavy_modules(modules) == [], f"scripts/{name}.py --help imports {heavy_modules(modules)}"


@pytest.mark.parametrize("name", NAMES)
def test_every_option_has_help(name):
    parser = load(name).build_parser()
    assert isinstance(parser, argparse.ArgumentParser)
    missing = [a.option_strings or [a.dest] for a in parser._actions
               if not isinstance(a, argparse._HelpAction)
               and (not a.help or not a.help.strip() or a.help == argparse.SUPPRESS)]
    assert missing == [], f"scripts/{name}.py: options without help: {missing}"
    assert parser.format_help().startswith("usage:")  # every %(default)s and the like formats


@pytest.mark.parametrize("name", NAMES)
def test_sensor_and_plant_choices_are_the_package_ones(name):
    from cartpole_sim.cells import SENSORS
    from cartpole_sim.plant.model import POLE_MODELS

    for a in load(name).build_parser()._actions:
        if a.dest in ("sensor", "sensors"):
            assert tuple(a.choices) == SENSORS, (name, a.dest)
        if a.dest in ("pole_model", "pole_models"):
            assert tuple(a.choices) == POLE_MODELS, (name, a.dest)


@pytest.mark.parametrize("name", NAMES)
def test_every_copied_constant_is_checked(name):
    module = load(name)
    checked = {n for s, n, _, _ in COPIES if s == name} | {n for s, n in SPECIAL if s == name}
    upper = {n for n in vars(module) if n.isupper() and not n.startswith("_")}
    assert upper - checked - OWN == set(), f"scripts/{name}.py: add these copies to COPIES"
    assert checked <= upper, f"scripts/{name}.py no longer holds {checked - upper}"


@pytest.mark.parametrize("name,attr,source,source_attr", COPIES,
                         ids=[f"{s}.{n}" for s, n, _, _ in COPIES])
def test_copied_constant_equals_the_package(name, attr, source, source_attr):
    expected = getattr(importlib.import_module(source), source_attr)
    if isinstance(expected, dict):
        expected = tuple(expected)
    got = getattr(load(name), attr)
    assert got == expected and type(got) is type(expected), (got, expected)


def test_control_report_default_out_is_the_package_one():
    from cartpole_control.studies.control_report import default_out

    assert load("control_report").DEFAULT_OUT == default_out()


def test_train_perception_defaults_are_train_configs():
    from cartpole_perception.train import TrainConfig

    defaults = TrainConfig()
    copied = vars(load("train_perception").DEFAULTS)
    assert copied == {k: getattr(defaults, k) for k in copied}


@pytest.mark.parametrize("name", CELL_ARGUMENT_SCRIPTS)
def test_cell_arguments_are_add_cell_arguments(name):
    from cartpole_sim.cells import add_cell_arguments

    reference = argparse.ArgumentParser()
    add_cell_arguments(reference)
    script = {a.dest: a for a in load(name).build_parser()._actions}
    for a in reference._actions:
        if isinstance(a, argparse._HelpAction):
            continue
        b = script[a.dest]
        assert (b.option_strings, b.type, b.nargs, b.default, b.required) == \
            (a.option_strings, a.type, a.nargs, a.default, a.required), (name, a.dest)
        assert (tuple(b.choices) if b.choices else None) == (tuple(a.choices) if a.choices else None), (name, a.dest)
