"""Exclusive ROS_DOMAIN_IDs on one host: an advisory lock file per id.

Two graphs on one ROS domain hear each other's topics, so every graph this project starts
(run_graph, sweeps on either backend, the bench, the sysid collection, the tests) takes its
domain from here. An id is held by an exclusive ``flock`` on ``LOCK_DIR/<id>.lock``; the
kernel drops the lock when the last process holding the file closes it, so a killed run never
leaks its id. The launcher hands the open lock file to its nodes (``DomainLease.fd``, passed to
every child), so the id stays taken until the last node of the graph has exited.

While held, the lock file holds the holder's JSON (pid, command line, run id, start time),
which is what a refused caller is told. A process that already holds an id and asks for it
again (a test fixture that took an id, then a run_graph on it) gets a nested lease on the same
lock, released with the outer one.

Ids: ROS 2 documents 0-101 as safe on Linux (higher ones can collide with ephemeral ports).
Without an explicit id a lease takes a free one of ``POOL`` (1-101; 0 is left to interactive
use, the default of every ROS tool). Locks guard against this project's own graphs of this
user; a graph started by hand, or by another user, is caught by the sim's check for foreign
nodes at start-up (sim_node.py) and kept out by the run identity (run_identity.py).
"""
from __future__ import annotations

import fcntl
import json
import os
import random
import sys
import tempfile
import time
from dataclasses import dataclass, field

SAFE_IDS = range(0, 102)
POOL = range(1, 102)


def lock_dir() -> str:
    """$CARTPOLE_DOMAIN_LOCKS, else $XDG_RUNTIME_DIR/cartpole_domains, else
    <tmp>/cartpole_domains-<uid>: one directory per user."""
    explicit = os.environ.get("CARTPOLE_DOMAIN_LOCKS")
    if explicit:
        return explicit
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    if runtime and os.path.isdir(runtime):
        return os.path.join(runtime, "cartpole_domains")
    return os.path.join(tempfile.gettempdir(), f"cartpole_domains-{os.getuid()}")


class DomainTaken(RuntimeError):
    """The requested domain id is held by another live graph on this host (or every id is)."""

    def __init__(self, domain_id: int | None, holder: dict | None, free: int | None, pool=POOL) -> None:
        self.domain_id, self.holder, self.free = domain_id, holder or {}, free
        if domain_id is None:
            text = f"every ROS domain id of {pool.start}..{pool.stop - 1} is held by a live graph on this host"
        else:
            who = describe_holder(self.holder)
            hint = f"; --domain-id {free} is free" if free is not None else ""
            text = f"ROS domain {domain_id} is held by another live graph on this host ({who}){hint}"
        super().__init__(text)


def describe_holder(holder: dict) -> str:
    if not holder.get("pid"):
        return "holder unknown: it is still starting"
    cmd = " ".join(holder.get("argv", []))[:120]
    return f"pid {holder['pid']}" + (f": {cmd}" if cmd else "") + (f", run {holder['run_id']}" if holder.get("run_id") else "")


def _path(domain_id: int, directory: str | None = None) -> str:
    return os.path.join(directory or lock_dir(), f"{domain_id}.lock")


def read_holder(domain_id: int, directory: str | None = None) -> dict | None:
    """The holder's JSON as its lease wrote it, or None (free, or never used)."""
    try:
        with open(_path(domain_id, directory)) as f:
            text = f.read()
    except OSError:
        return None
    try:
        return json.loads(text) if text.strip() else {}
    except ValueError:
        return {}


@dataclass
class DomainLease:
    """A held domain id. ``fd`` is the open lock file (hand it to child processes with
    ``pass_fds`` to keep the id theirs until they exit). Release it, or use it as a context
    manager; the kernel releases it when the process dies."""

    domain_id: int
    fd: int
    path: str
    _depth: list = field(default_factory=lambda: [1], repr=False)  # shared by nested leases

    def release(self) -> None:
        if self.fd < 0:
            return
        self._depth[0] -= 1
        if self._depth[0] == 0:
            _HELD.pop(self.domain_id, None)
            os.close(self.fd)  # drops the flock (unless a child still holds the file open)
        self.fd = -1

    def __enter__(self) -> "DomainLease":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def introspect_hint(domain_id: int) -> str:
    """The line a user types in another terminal to see the graph on `domain_id`."""
    return f"ROS_DOMAIN_ID={domain_id} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ros2 topic list"


_HELD: dict[int, DomainLease] = {}  # the ids this process holds, outermost lease


def _try_lock(domain_id: int, directory: str, info: dict) -> DomainLease | None:
    held = _HELD.get(domain_id)
    if held is not None and held.fd >= 0:
        held._depth[0] += 1
        return DomainLease(domain_id, held.fd, held.path, held._depth)
    path = _path(domain_id, directory)
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(info).encode(), 0)
    lease = DomainLease(domain_id, fd, path)
    _HELD[domain_id] = lease
    return lease


def is_free(domain_id: int, directory: str | None = None) -> bool:
    """Whether no live process holds the id (a momentary answer)."""
    if domain_id in _HELD:
        return False
    directory = directory or lock_dir()
    path = _path(domain_id, directory)
    if not os.path.exists(path):
        return True
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    finally:
        os.close(fd)  # closing drops the probe's lock at once


def first_free(directory: str | None = None, pool=POOL) -> int | None:
    return next((i for i in pool if is_free(i, directory)), None)


def acquire(domain_id: int | None = None, run_id: str = "", directory: str | None = None,
            pool=POOL) -> DomainLease:
    """Hold `domain_id`, or (None) a free id of `pool`, for this process.

    Raises DomainTaken naming the holder (and a free id) if the id is held by another live
    process, ValueError for an id outside 0-101."""
    directory = directory or lock_dir()
    os.makedirs(directory, mode=0o700, exist_ok=True)
    info = {"pid": os.getpid(), "argv": sys.argv[:8], "run_id": run_id, "started": time.time()}
    if domain_id is not None:
        if domain_id not in SAFE_IDS:
            raise ValueError(f"ROS domain id must be in {SAFE_IDS.start}..{SAFE_IDS.stop - 1} "
                             f"(the ids ROS 2 documents as safe on Linux), got {domain_id}")
        lease = _try_lock(domain_id, directory, info)
        if lease is None:
            raise DomainTaken(domain_id, read_holder(domain_id, directory), first_free(directory, pool))
        return lease
    ids = list(pool)
    start = random.randrange(len(ids))  # a random start: a just-freed id is not the next taken
    for i in ids[start:] + ids[:start]:
        if i in _HELD:
            continue  # held by this process already: another of its graphs runs there
        lease = _try_lock(i, directory, info)
        if lease is not None:
            return lease
    raise DomainTaken(None, None, None, pool)
