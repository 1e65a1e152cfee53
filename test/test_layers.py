"""The import rule (cartpole_sim/layering.py): no import runs up a layer, not even inside a
function; the check finds one when it is there."""
import os

from cartpole_sim import layering


def test_no_module_imports_a_layer_above_its_own():
    assert layering.violations() == []


def test_no_package_imports_scripts_and_the_experiments_are_on_top():
    assert layering.layer_of("cartpole_sim.runtime.graph") == "sim"
    assert layering.layer_of("cartpole_sim.experiments.sweep") == "experiments"
    assert layering.layer_of("cartpole_perception.estimator") == "perception"
    assert layering.layer_of("cartpole_control.sysid.arxhk") == "control"
    assert layering.layer_of("numpy") is None
    assert layering.LAYERS.index("experiments") > layering.LAYERS.index("control")


def test_a_forbidden_import_inside_a_function_is_found(tmp_path):
    root = tmp_path
    for pkg in ("cartpole_sim", "cartpole_sim/experiments", "cartpole_perception", "cartpole_control"):
        os.makedirs(root / pkg, exist_ok=True)
        (root / pkg / "__init__.py").write_text("")
    (root / "cartpole_sim" / "physics.py").write_text(
        "import numpy as np\n\n\ndef f():\n    from cartpole_control.synthesis.hinf import HinfController\n    return 1\n")
    (root / "cartpole_sim" / "sim_node.py").write_text("from .experiments import sweep\n")
    (root / "cartpole_perception" / "net.py").write_text("from cartpole_sim import camera\nimport cartpole_control\n")
    (root / "cartpole_sim" / "experiments" / "run.py").write_text(
        "from cartpole_control import hinf\nfrom ..graph import run\n")  # allowed: the top imports below
    (root / "cartpole_control" / "study.py").write_text("from cartpole_sim.experiments.sweep import Cell\n")
    files = layering.project_files(str(root))
    got = layering.violations(files, str(root))
    assert got == sorted([
        "cartpole_control/study.py:1: control imports cartpole_sim.experiments.sweep (experiments)",
        "cartpole_perception/net.py:2: perception imports cartpole_control (control)",
        "cartpole_sim/sim_node.py:1: sim imports cartpole_sim.experiments (experiments)",
        "cartpole_sim/sim_node.py:1: sim imports cartpole_sim.experiments.sweep (experiments)",
        "cartpole_sim/physics.py:5: sim imports cartpole_control.synthesis.hinf (control)",
    ]), got


def test_rooms_follow_the_same_rule_inside_a_package(tmp_path):
    """Inside cartpole_sim and cartpole_control a room (subpackage) imports its own and those below
    it (layering.ROOMS): the plant never imports the graph runtime, identification never imports
    the studies; the other way is allowed."""
    root = tmp_path
    for pkg in ("cartpole_sim", "cartpole_sim/plant", "cartpole_sim/runtime", "cartpole_control",
                "cartpole_control/sysid", "cartpole_control/studies", "cartpole_perception"):
        os.makedirs(root / pkg, exist_ok=True)
        (root / pkg / "__init__.py").write_text("")
    (root / "cartpole_sim" / "plant" / "camera.py").write_text(
        "def f():\n    from cartpole_sim.runtime import protocol\n")
    (root / "cartpole_sim" / "runtime" / "graph.py").write_text("from cartpole_sim.plant import camera\n")
    (root / "cartpole_sim" / "cells.py").write_text("from cartpole_sim.plant.camera import f\n")
    (root / "cartpole_control" / "sysid" / "fit.py").write_text("from ..studies.report import table\n")
    (root / "cartpole_control" / "studies" / "report.py").write_text("from cartpole_control.sysid import fit\n")
    got = layering.violations(layering.project_files(str(root)), str(root))
    assert got == sorted([
        "cartpole_control/sysid/fit.py:1: cartpole_control.sysid imports cartpole_control.studies.report "
        "(cartpole_control.studies)",
        "cartpole_sim/plant/camera.py:2: cartpole_sim.plant imports cartpole_sim.runtime (cartpole_sim.runtime)",
        "cartpole_sim/plant/camera.py:2: cartpole_sim.plant imports cartpole_sim.runtime.protocol "
        "(cartpole_sim.runtime)",
    ]), got
    assert layering.room_of("cartpole_sim.cells") == "cartpole_sim"
    assert layering.room_of("cartpole_sim.experiments.sweep") is None
    assert layering.room_of("cartpole_perception.cnn") is None
