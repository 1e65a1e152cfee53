"""The package installs the way colcon installs an ament_python package."""
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = ("sim_node", "perception_node", "zero_controller", "lqr_controller", "hinf_controller",
         "excitation_controller", "sac_controller", "recorder")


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
    assert list(prefix.glob("lib/python*/site-packages/cartpole_sim/fastdds.xml"))


def test_package_xml_is_format_3_ament_python_with_the_ros_deps():
    root = ET.parse(os.path.join(ROOT, "package.xml")).getroot()
    assert root.get("format") == "3" and root.findtext("name") == "visual_cartpole"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.iter("exec_depend")}
    for key in ("rclpy", "rmw_fastrtps_cpp", "sensor_msgs", "geometry_msgs", "diagnostic_msgs",
                "rosgraph_msgs", "python3-numpy", "python3-pybullet-pip", "python3-torch"):
        assert key in deps, key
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
