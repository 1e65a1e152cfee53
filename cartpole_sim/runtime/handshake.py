"""The sim's side of the episode reset handshake (protocol.py, steps 1 and 4), without ROS.

An episode's ``start`` event is published (and repeated) until every expected node has
acknowledged it: ``expected`` maps each acknowledging role (controller, recorder) to how many
nodes of it the sim waits for. An ack counts only from a node that plays the role it claims in
the graph (asked through ``lookup``), only for the current episode, only while the start is
unanswered, and once per node; recorder progress counts only from a recorder. Everything else
is dropped and counted by kind in ``rejected``. Times are wall-clock seconds (any monotonic
clock; the node passes time.monotonic()).
"""
from __future__ import annotations

import json
from typing import Callable, Iterable, Mapping

REJECTION_KINDS = ("malformed", "unknown_node", "other_episode", "duplicate")


class EpisodeHandshake:
    """Acks of the current episode's start, and the checks every ack and progress event passes.

    ``lookup(role)`` returns the names of the nodes now in the graph in that role; it is asked
    only for a name not seen in that role before (the graph query is slow, and a node, once
    seen, stays known).
    """

    def __init__(self, expected: Mapping[str, int], lookup: Callable[[str], Iterable[str]]) -> None:
        self.expected = dict(expected)
        self.lookup = lookup
        self.known: dict[str, set[str]] = {role: set() for role in self.expected}
        self.acks: set[tuple[str, str]] = set()
        self.awaiting = False  # between an episode's start event and its first frame
        self.started_s = 0.0  # when the current start was first published [s]
        self.published_s = 0.0  # when it was last (re)published [s]
        self.rejected = {kind: 0 for kind in REJECTION_KINDS}

    # ---- the current start ---------------------------------------------------------------
    def begin(self, now_s: float) -> None:
        """A new episode's start is about to be published at `now_s` [s]: forget the old acks."""
        self.acks.clear()
        self.awaiting = True
        self.started_s = now_s

    def start_published(self, now_s: float) -> None:
        """The start event was (re)published at `now_s` [s]."""
        self.published_s = now_s

    def end_wait(self) -> None:
        """The episode's first frame goes out (every ack came, or the sim stopped waiting)."""
        self.awaiting = False

    @property
    def complete(self) -> bool:
        """Every expected node of every role has acknowledged the current start."""
        roles = [role for role, _ in self.acks]
        return all(roles.count(role) >= n for role, n in self.expected.items())

    def repeat_due(self, now_s: float, repeat_s: float) -> bool:
        """The start is unanswered and was last published more than `repeat_s` [s] ago."""
        return self.awaiting and now_s - self.published_s > repeat_s

    def overdue(self, now_s: float, timeout_s: float) -> bool:
        """The start is unanswered more than `timeout_s` [s] after it was first published."""
        return self.awaiting and now_s - self.started_s > timeout_s

    # ---- incoming events -------------------------------------------------------------------
    def plays_role(self, node: str, role: str) -> bool:
        """Whether a node named `node` is in the graph as `role` claims."""
        if role not in self.known:
            return False
        known = self.known[role]
        if node not in known:
            known.update(self.lookup(role))
        return node in known

    def reject(self, kind: str) -> None:
        """Count an event dropped for `kind` (one of REJECTION_KINDS)."""
        self.rejected[kind] += 1

    def ack(self, role: str, node: str, episode: int, current_episode: int) -> bool:
        """Take `node`'s ack (as `role`) of `episode`'s start; False (and counted) if dropped."""
        if not self.plays_role(node, role):
            self.reject("unknown_node")
            return False
        if episode != current_episode:
            self.reject("other_episode")
            return False
        if (role, node) in self.acks or not self.awaiting:
            self.reject("duplicate")
            return False
        self.acks.add((role, node))
        return True

    def progress(self, role: str, node: str, counts_json: str) -> dict[str, int] | None:
        """Messages written per topic by `node` (which must play `role`, the recorder role),
        parsed from its progress event's JSON; None (and counted) if dropped."""
        if not self.plays_role(node, role):
            self.reject("unknown_node")
            return None
        try:
            return {str(k): int(v) for k, v in json.loads(counts_json).items()}
        except (ValueError, TypeError, AttributeError):
            self.reject("malformed")
            return None
