"""Another graph on this graph's domain, found by node name at start-up, without ROS.

Exclusive domains (domains.py) keep this project's graphs apart, but not a graph started by
hand (node scripts in other terminals), by another user, or by a tool that ignores the locks.
Before its first episode the sim lists the nodes on its domain; more nodes under one of the
graph's names than the graph launched means another graph is there, and the sim refuses to
start (exit code FOREIGN_NODES_EXIT). Names outside GUARDED (a live view, ros2 CLI nodes, the
tests' stray helpers) never count.

Node names come by discovery (each process announces its nodes on ``ros_discovery_info``),
and under load a graph already running on the domain can be named seconds after this graph's
own endpoints have matched: a check made the moment the graph is assembled can miss it (seen
in CI: the refused run started). So ForeignNodeCheck gives discovery DISCOVERY_SETTLE_S from
the sim's start before it calls the domain clear; a graph takes longer than that to assemble
anyway (its controller imports torch), so the wait rarely delays a run.
"""
from __future__ import annotations

from collections import Counter
from fnmatch import fnmatchcase
from typing import Iterable

# The names of the nodes a graph runs: every controller node is named <kind>_controller.
GUARDED = ("cartpole_sim", "cartpole_perception", "cartpole_recorder", "*_controller")
FOREIGN_NODES_EXIT = 4  # the sim's exit code when it refuses to start
DISCOVERY_SETTLE_S = 3.0  # [s] from the sim's start before a domain without excess is clear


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


class ForeignNodeCheck:
    """The start-up check, called at every watchdog tick once the graph is assembled.

    ``verdict(now_s, seen)``: None while discovery may still be naming nodes (before
    `begin_s` + `settle_s`: an excess found earlier may not be the whole other graph yet, and
    the refusal names what it found), else {guarded name: excess}, empty when the domain holds
    only this graph. Times are seconds of a monotonic clock."""

    def __init__(self, expected: Iterable[str], begin_s: float,
                 settle_s: float = DISCOVERY_SETTLE_S) -> None:
        if settle_s < 0:
            raise ValueError(f"settle_s must be >= 0, got {settle_s}")
        self.expected = list(expected)
        self.clear_at_s = begin_s + settle_s

    def verdict(self, now_s: float, seen: Iterable[str]) -> dict[str, int] | None:
        if now_s < self.clear_at_s:
            return None
        return foreign_nodes(seen, self.expected)
