"""Cell names and the plant: every file of a rod cell says so, and no file crosses plants."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from cartpole_sim.cells import (cell_name, check_same_plant, hinf_file, parse_cell_name,
                                recorded_pole_model, sac_file)
from cartpole_sim.runtime.graph import GraphSpec, node_commands
from cartpole_sim.experiments.sweep import Cell, grid
from cartpole_sim.experiments.sweep_report import aggregate, missing_models, trends

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_names_of_the_two_plants_differ_and_parse_back():
    assert cell_name("true", 1.0) == "true_l0_1.00"
    assert cell_name("depth", 0.7, "uniform_rod") == "depth_l0_0.70_rod"
    assert hinf_file("n4sid", "true", 0.9, "uniform_rod") == "hinf_n4sid_true_l0_0.90_rod.json"
    assert sac_file("rgb", 0.8) == "sac_rgb_l0_0.80.zip"
    for pm in ("point_mass", "uniform_rod"):
        assert parse_cell_name(cell_name("rgb", 0.8, pm)) == ("rgb", 0.8, pm)
    with pytest.raises(ValueError):
        cell_name("true", 1.0, "rod")
    with pytest.raises(ValueError):
        parse_cell_name("true_l0_1.00_seed0")


def test_metadata_without_a_plant_is_point_mass_and_other_plants_are_refused():
    assert recorded_pole_model({}) == "point_mass"
    check_same_plant({"pole_model": "uniform_rod"}, "uniform_rod", "f.json")
    with pytest.raises(ValueError, match="uniform_rod"):
        check_same_plant({"pole_model": "uniform_rod"}, "point_mass", "f.json")
    with pytest.raises(ValueError, match="point_mass"):
        check_same_plant({}, "uniform_rod", "f.json")


def test_the_plant_reaches_the_sim_and_every_controller_node(tmp_path):
    for controller in ("hinf", "sac", "lqr"):
        cmds = node_commands(GraphSpec(controller=controller, sensor="depth" if controller != "lqr" else "true",
                                       pole_model="uniform_rod"), str(tmp_path))
        assert "pole_model:='uniform_rod'" in cmds["sim"]
        assert "pole_model:='uniform_rod'" in cmds["controller"], (controller, cmds["controller"])


def test_sweep_cells_of_the_rod_are_named_and_reported_apart():
    cells = grid([1.0], ["true"], ["hinf"], [0], 3, ("point_mass", "uniform_rod"))
    assert [c.key for c in cells] == ["hinf_true_l0_1.00_seed0", "hinf_true_l0_1.00_rod_seed0"]
    assert Cell(1.0, "true", "hinf", 0, 3).pole_model == "point_mass"  # records made before the rod
    rec = {"fixation": 1.0, "sensor": "true", "controller": "sac", "seed": 0, "steps": 10, "steps_per_s": 1.0}
    cells = aggregate([{**rec, "rewards": [500] * 5},  # no pole_model: a point-mass record
                       {**rec, "rewards": [20] * 5, "pole_model": "uniform_rod"},
                       {**rec, "fixation": 0.9, "rewards": [400] * 5},
                       {**rec, "fixation": 0.9, "rewards": [100] * 5, "pole_model": "uniform_rod"}])
    by = {(c["fixation"], c["pole_model"]): c["mean_reward"] for c in cells}
    assert by == {(1.0, "point_mass"): 500, (1.0, "uniform_rod"): 20, (0.9, "point_mass"): 400,
                  (0.9, "uniform_rod"): 100}
    held = {t["pole_model"]: t["held"] for t in trends(cells) if t["trend"] == "worse with lower l0"}
    assert held == {"point_mass": True, "uniform_rod": False}  # the rod's 0.9 beats its 1.0


def test_missing_rod_files_are_named_with_the_flag_that_makes_them():
    missing = missing_models(grid([0.55], ["true"], ["hinf", "sac"], [0], 1, ("uniform_rod",)))
    assert any("hinf_n4sid_true_l0_0.55_rod.json" in m and "--pole-model uniform_rod" in m for m in missing)
    assert any("sac_true_l0_0.55_rod.zip" in m and "--pole-model uniform_rod" in m for m in missing)


def _save_hinf(path, pole_model):
    import control

    from cartpole_control.synthesis.hinf import save_controller

    K = control.ss(np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.array([[-50.0]]), 0.02)
    save_controller(str(path), K, {} if pole_model is None else {"pole_model": pole_model})


def test_a_rod_controller_is_never_loaded_for_a_point_mass_cell(tmp_path):
    from cartpole_control.synthesis.hinf import HinfController, controller_path

    _save_hinf(tmp_path / "hinf_n4sid_true_l0_0.90_rod.json", "uniform_rod")
    path = controller_path("true", 0.9, "best", str(tmp_path), pole_model="uniform_rod")
    assert path.endswith("hinf_n4sid_true_l0_0.90_rod.json")
    assert HinfController.from_file(path, pole_model="uniform_rod").D == -50.0
    with pytest.raises(ValueError, match="uniform_rod"):
        HinfController.from_file(path, pole_model="point_mass")
    # the point-mass cell looks for its own file, which is not there, and never the rod's
    assert not os.path.exists(controller_path("true", 0.9, "best", str(tmp_path)))


def test_the_sac_node_refuses_a_policy_made_for_the_other_plant(tmp_path, domain_id):
    """A rod policy passed to a point-mass cell exits 2 at start, naming both plants."""
    from cartpole_control.sac.policy import policy_path
    from cartpole_sim.runtime.graph import graph_env

    src = policy_path("true", 1.0)  # a shipped point-mass policy, relabelled as a rod one
    dst = tmp_path / "sac_true_l0_1.00_rod.zip"
    dst.write_bytes(open(src, "rb").read())
    meta = json.load(open(os.path.splitext(src)[0] + ".json"))
    (tmp_path / "sac_true_l0_1.00_rod.json").write_text(json.dumps({**meta, "pole_model": "uniform_rod"}))
    p = subprocess.run([sys.executable, "-m", "cartpole_control.nodes.sac_node", "--ros-args",
                        "-p", f"policy_path:={dst}", "-p", "pole_model:=point_mass"],
                       env=graph_env(domain_id), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert "uniform_rod" in p.stderr and "point_mass" in p.stderr, p.stderr


def test_the_hinf_node_refuses_a_controller_made_for_the_other_plant(tmp_path, domain_id):
    """A point-mass controller file given to a rod cell exits 2 at start, naming both plants."""
    from cartpole_sim.runtime.graph import graph_env

    _save_hinf(tmp_path / "hinf.json", "point_mass")
    p = subprocess.run([sys.executable, "-m", "cartpole_control.nodes.hinf_node", "--ros-args",
                        "-p", f"controller_path:={tmp_path / 'hinf.json'}", "-p", "pole_model:=uniform_rod"],
                       env=graph_env(domain_id), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert "uniform_rod" in p.stderr and "point_mass" in p.stderr, p.stderr


def test_a_sac_recipe_names_the_policy_train_sac_writes_for_it():
    from cartpole_control.sac.training import TrainingConfig, policy_stem

    paper = TrainingConfig(critic="z", actor_input="raw", forces=0, pole_model="uniform_rod")
    assert sac_file("true", 1.0, "uniform_rod", "paper") == "sac_true_l0_1.00_critic-z_raw_u0_rod.zip"
    assert os.path.basename(policy_stem("true", 1.0, paper)) + ".zip" == sac_file("true", 1.0, "uniform_rod", "paper")
    for sensor in ("true", "depth", "rgb"):  # the paper's recipe has no force history on any sensor
        pm = TrainingConfig(critic="z", actor_input="raw", forces=0)
        assert os.path.basename(policy_stem(sensor, 0.8, pm)) + ".zip" == sac_file(sensor, 0.8, recipe="paper")
    assert sac_file("rgb", 0.8, recipe="shipped") == sac_file("rgb", 0.8)
    with pytest.raises(ValueError):
        sac_file("true", 1.0, recipe="mine")


def test_a_scripts_sensor_l0_argument_parses_or_says_why():
    import argparse

    import pytest

    from cartpole_sim.cells import sensor_l0_arg

    assert sensor_l0_arg("depth:0.9") == ("depth", 0.9)
    for bad in ("lidar:0.9", "true", "true:x"):
        with pytest.raises(argparse.ArgumentTypeError):
            sensor_l0_arg(bad)
