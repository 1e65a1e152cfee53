"""Another graph on this graph's domain, found by node name at start-up, without ROS.

Exclusive domains (domains.py) keep this project's graphs apart, but not a graph started by
hand (node scripts in other terminals), by another user, or by a tool that ignores the locks.
Before its first episode the sim lists the nodes on its domain; more nodes under one of the
graph's names than the graph launched means another graph is there, and the sim refuses to
start (exit code FOREIGN_NODES_EXIT). Names outside GUARDED (a live view, ros2 CLI nodes, the
tests' stray helpers) never count.
"""
from __future__ import annotations

from collections import Counter
from fnmatch import fnmatchcase
from typing import Iterable

# The names of the nodes a graph runs: every controller node is named <kind>_controller.
GUARDED = ("cartpole_sim", "cartpole_perception", "cartpole_recorder", "*_controller")
FOREIGN_NODES_EXIT = 4  # the sim's exit code when it refuses to start


def parse_expected(text: str) -> list[str]:
    """The sim's ``graph_nodes`` parameter ("cartpole_sim,*_controller,..."): the GUARDED
    names (patterns) of the nodes its launcher started, one entry per node."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in GUARDED]
    if unknown:
        raise ValueError(f"graph_nodes entries must be among {GUARDED}, got {unknown}")
    return names


def foreign_nodes(seen: Iterable[str], expected: Iterable[str]) -> dict[str, int]:
    """{guarded name: how many more nodes match it than expected} for every name in excess.

    `seen`: the node names on the domain (this node's own included); `expected`: the graph's
    entries as parse_expected returns them."""
    want = Counter(expected)
    seen = list(seen)
    excess = {}
    for pattern in GUARDED:
        n = sum(fnmatchcase(name, pattern) for name in seen)
        if n > want[pattern]:
            excess[pattern] = n - want[pattern]
    return excess
