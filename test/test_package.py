"""The package installs the way colcon installs an ament_python package."""
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = ("sim_node", "perception_node", "zero_controller", "lqr_controller", "hinf_controller",
         "excitation_controller", "sac_controller", "mpc_controller", "scheduled_controller", "recorder")


def test_setup_installs_ament_marker_package_xml_and_node_executables(tmp_path):
    subprocess.run([sys.executable, "setup.py", "-q", "build", "--build-base", str(tmp_path / "build"),
                    "install", "--prefix", str(tmp_path / "install"),
                    "--single-version-externally-managed", "--record", str(tmp_path / "rec.txt")],
                   cwd=ROOT, check=True, capture_output=True)
    prefix = tmp_path / "install"
    assert (prefix / "share/ament_index/resource_index/packages/visual_cartpole").is_file()
    assert (prefix / "share/visual_cartpole/package.xml").is_file()
    for node in NODES:  # where `ros2 run visual_cartpole <node>` looks
        assert os.access(prefix / "lib/visual_cartpole" / node, os.X_OK), node
    assert list(prefix.glob("lib/python*/site-packages/cartpole_sim/runtime/fastdds.xml"))


def test_package_xml_is_format_3_ament_python_with_the_ros_deps():
    root = ET.parse(os.path.join(ROOT, "package.xml")).getroot()
    assert root.get("format") == "3" and root.findtext("name") == "visual_cartpole"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.iter("exec_depend")}
    for key in ("rclpy", "rmw_fastrtps_cpp", "sensor_msgs", "geometry_msgs", "diagnostic_msgs",
                "rosgraph_msgs", "python3-numpy", "python3-pybullet-pip", "python3-torch", "python-control-pip"):
        assert key in deps, key
    # keys ros/rosdistro does not have (checked at 8468e88): `rosdep install` would fail on them
    unresolvable = {"python3-control-pip", "python3-slycot-pip", "python3-mcap-pip",
                    "python3-mcap-ros2-support-pip", "python3-foxglove-sdk-pip"}
    assert not deps & unresolvable, deps & unresolvable
    assert "python3-pytest" in {e.text for e in root.iter("test_depend")}


def test_requirements_pin_every_dependency_exactly():
    with open(os.path.join(ROOT, "requirements.txt")) as f:
        reqs = [line.split("#")[0].strip() for line in f if line.split("#")[0].strip()]
    assert all("==" in r for r in reqs), reqs
    assert "torch==2.13.0" in reqs
    names = {r.split("==")[0] for r in reqs}
    for name in ("ros-jazzy-rclpy", "ros-jazzy-common-interfaces", "ros-jazzy-rmw-fastrtps-cpp",
                 "pybullet", "control", "slycot", "numpy", "opencv-python-headless", "mcap",
                 "mcap-ros2-support", "gymnasium"):
        assert name in names, name


def test_a_non_editable_install_runs_a_graph_and_a_report_outside_the_source_tree(tmp_path):
    """`pip install .` into a target directory, then, from a directory outside the checkout and
    with the target first on the path, one sweep cell (an H-infinity graph episode through the
    nodes, its controller and the paper's table read as package data) and its report."""
    target, work = tmp_path / "site", tmp_path / "elsewhere"
    work.mkdir()
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(target), ROOT], check=True, capture_output=True, timeout=600)
    code = f"""
import json, cartpole_sim, cartpole_control.synthesis.hinf as hinf
from cartpole_sim.experiments.sweep import SweepOptions, grid
from cartpole_sim.experiments.sweep_report import run_and_report
assert cartpole_sim.__file__.startswith({str(target)!r}), cartpole_sim.__file__
assert hinf.CONTROLLER_DIR.startswith({str(target)!r}), hinf.CONTROLLER_DIR
rep = run_and_report(grid([1.0], ["true"], ["hinf"], [0], 2), "out", "bags", "installed", SweepOptions(workers=1))
print(json.dumps(rep["cells"]))
"""
    env = {**os.environ, "PYTHONPATH": str(target)}  # the cell takes a free domain
    p = subprocess.run([sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    cell = json.loads(p.stdout.strip().splitlines()[-1])[0]
    assert cell["episodes"] == 2 and cell["mean_reward"] == 500.0, cell
    assert cell["paper_mean_reward"] == 380.44 and cell["hinf_controller"]  # package data read
    assert (work / "out" / "tab1.md").is_file() and not (tmp_path / "out").exists()


def test_committed_reports_and_metadata_hold_no_absolute_paths_of_this_checkout():
    from cartpole_sim.result_store import REPO_ROOT, display_path

    assert display_path(os.path.join(REPO_ROOT, "runs", "x.jsonl")) == os.path.join("runs", "x.jsonl")
    assert display_path("/elsewhere/x") == "/elsewhere/x"
    tracked = subprocess.run(["git", "ls-files", "reports", "cartpole_perception/models", "cartpole_control/controllers",
                              "cartpole_control/policies", "docs", "README.md"], cwd=REPO_ROOT,
                             capture_output=True, text=True).stdout.split()
    if not tracked:
        pytest.skip("not a git checkout")
    texts = [p for p in tracked if p.endswith((".json", ".md", ".csv"))]
    found = [p for p in texts if REPO_ROOT in open(os.path.join(REPO_ROOT, p), errors="replace").read()]
    assert found == [], f"absolute paths of {REPO_ROOT} in {found[:5]}"
