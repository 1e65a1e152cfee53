"""ament_python package: `pip install -e .` in a venv, or `colcon build` on a ROS 2 Jazzy host.

Python dependencies are pinned once, in requirements.txt; package.xml names them by rosdep key.
"""
from setuptools import find_packages, setup

PACKAGE = "visual_cartpole"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["cartpole_sim*", "cartpole_perception*", "cartpole_control*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", ["launch/cartpole.launch.py"]),
    ],
    package_data={"cartpole_sim": ["paper_results.json", "paper_results.md"], "cartpole_sim.runtime": ["fastdds.xml"], "cartpole_sim.live": ["foxglove_layout.json"], "cartpole_perception": ["models/*.pt", "models/*.json"],
                  "cartpole_control": ["controllers/*.json", "policies/*.zip", "policies/*.json"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="visual_cartpole developers",
    description="Perception-based cartpole control vs. the limits of robust control (L4DC 2021), on ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "sim_node = cartpole_sim.nodes.sim_node:main",
            "perception_node = cartpole_perception.perception_node:main",
            "zero_controller = cartpole_control.nodes.zero_node:main",
            "lqr_controller = cartpole_control.nodes.lqr_node:main",
            "hinf_controller = cartpole_control.nodes.hinf_node:main",
            "excitation_controller = cartpole_control.nodes.excitation_node:main",
            "sac_controller = cartpole_control.nodes.sac_node:main",
            "mpc_controller = cartpole_control.nodes.mpc_node:main",
            "scheduled_controller = cartpole_control.nodes.scheduled_node:main",
            "recorder = cartpole_sim.bags.recorder_node:main",
            "live_view = cartpole_sim.live.view_node:main",
        ],
    },
)
