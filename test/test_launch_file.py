"""launch/cartpole.launch.py: its arguments are the graph's, and (where ros2 launch is
installed: it is not on PyPI, docs/graph.md says how) it describes a launch."""
import ast
import os

import pytest

from cartpole_sim.runtime.graph import GraphSpec

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCH = os.path.join(ROOT, "launch", "cartpole.launch.py")


def _arguments():
    tree = ast.parse(open(LAUNCH).read())
    node = next(n for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "ARGUMENTS")
    return [(e.elts[0].value, e.elts[1].value) for e in node.value.elts]


def test_every_launch_argument_is_a_graph_spec_field_with_its_default():
    spec, fields = GraphSpec(), GraphSpec.__dataclass_fields__
    args = dict(_arguments())
    assert set(args) <= set(fields) and {"controller", "sensor", "fixation", "episodes", "bag"} <= set(args)
    for name, default in args.items():
        if name in ("episodes", "controller", "domain_id", "bag"):  # the launch's own defaults
            continue
        assert str(getattr(spec, name)) == default, name


def test_the_launch_description_declares_the_arguments():
    try:  # the repo's launch/ folder alone is an empty namespace package, not ROS's launch
        from launch import LaunchDescription  # noqa: F401
    except ImportError:
        pytest.skip("ROS 2 launch is not installed (not on PyPI; docs/graph.md, Launch)")
    import importlib.util

    loader = importlib.util.spec_from_file_location("cartpole_launch", LAUNCH)
    module = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(module)
    names = [a.name for a in module.generate_launch_description().get_launch_arguments()]
    assert names == [n for n, _ in _arguments()]
