"""The import rule (cartpole_sim/layering.py): no import runs up a layer, not even inside a
function; the check finds one when it is there."""
import os

from cartpole_sim import layering


def test_no_module_imports_a_layer_above_its_own():
    assert layering.violations() == []


def test_no_package_imports_scripts_and_the_experiments_are_on_top():
    assert layering.layer_of("cartpole_sim.graph") == "sim"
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
    (root / "cartpole_sim" / "plant.py").write_text(
        "import numpy as np\n\n\ndef f():\n    from cartpole_control.hinf import HinfController\n    return 1\n")
    (root / "cartpole_sim" / "node.py").write_text("from .experiments import sweep\n")
    (root / "cartpole_perception" / "net.py").write_text("from cartpole_sim import camera\nimport cartpole_control\n")
    (root / "cartpole_sim" / "experiments" / "run.py").write_text(
        "from cartpole_control import hinf\nfrom ..graph import run\n")  # allowed: the top imports below
    (root / "cartpole_control" / "study.py").write_text("from cartpole_sim.experiments.sweep import Cell\n")
    files = layering.project_files(str(root))
    got = layering.violations(files, str(root))
    assert got == sorted([
        "cartpole_control/study.py:1: control imports cartpole_sim.experiments.sweep (experiments)",
        "cartpole_perception/net.py:2: perception imports cartpole_control (control)",
        "cartpole_sim/node.py:1: sim imports cartpole_sim.experiments (experiments)",
        "cartpole_sim/node.py:1: sim imports cartpole_sim.experiments.sweep (experiments)",
        "cartpole_sim/plant.py:5: sim imports cartpole_control.hinf (control)",
    ]), got
