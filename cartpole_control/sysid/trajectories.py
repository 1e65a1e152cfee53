"""Input/output trajectories for identification, from bags or arrays, and sample budgets.

Row t of a trajectory is frame t: the state x_t, the measured fixation z_t and the force u_t
that answered it (applied from t to t+1). The last frame of an episode may have no answer
(u = NaN). A *sample* is one frame with its answer, the unit of the paper's budgets
(100 to 20,000 data points, Appendix E).
"""
from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cartpole_sim.result_store import DIGEST_CHARS


@dataclass
class Trajectory:
    state: np.ndarray  # (T, 4) h [m], h' [m/s], theta [rad], theta' [rad/s]
    z: np.ndarray  # (T,) fixation measurement [m]
    u: np.ndarray  # (T,) force [N], NaN where no answer was recorded

    def __post_init__(self) -> None:
        self.state = np.asarray(self.state, float).reshape(-1, 4)
        self.z = np.asarray(self.z, float).reshape(-1)
        self.u = np.asarray(self.u, float).reshape(-1)
        if not len(self.state) == len(self.z) == len(self.u):
            raise ValueError("state, z and u must have one row per frame")

    @property
    def samples(self) -> int:
        """Frames with a finite measurement and answer."""
        return int(np.sum(np.isfinite(self.z) & np.isfinite(self.u)))

    def head(self, frames: int) -> "Trajectory":
        return Trajectory(self.state[:frames], self.z[:frames], self.u[:frames])

    def valid(self) -> "Trajectory":
        """The leading run of frames with finite z and state (u may be NaN at its end)."""
        ok = np.isfinite(self.z) & np.all(np.isfinite(self.state), axis=1)
        n = len(ok) if ok.all() else int(np.argmin(ok))
        return self.head(n)


def from_bag(path: str) -> list[Trajectory]:
    """Every finished episode of a bag recorded by the graph, as a trajectory."""
    from cartpole_sim.bags.reader import BagReader

    out = []
    for ep in BagReader(path).episodes():
        t = Trajectory(ep.state, ep.z, ep.u).valid()
        if len(t.z) >= 2:
            out.append(t)
    return out


def from_bags(paths: list[str]) -> list[Trajectory]:
    """Trajectories of every bag under `paths`: bag directories, or folders of bags (a
    collect_sysid.py cell holds part_000/, part_001/, ...), in sorted order."""
    import os

    bags = []
    for p in paths:
        if os.path.exists(os.path.join(p, "metadata.yaml")) or os.path.isfile(p):
            bags.append(p)
        elif os.path.isdir(p):
            bags += sorted(os.path.join(p, d) for d in os.listdir(p)
                           if os.path.exists(os.path.join(p, d, "metadata.yaml")))
        else:
            raise FileNotFoundError(f"{p}: no bag and no folder of bags")
    if not bags:
        raise FileNotFoundError(f"no bags under {paths}")
    return [t for b in bags for t in from_bag(b)]


def take_budget(trajs: list[Trajectory], samples: int, rng: np.random.Generator) -> list[Trajectory]:
    """Whole trajectories in random order until `samples` samples, the last one cut to fit.

    Raises ValueError when the pool holds fewer samples than asked.
    """
    total = sum(t.samples for t in trajs)
    if samples > total:
        raise ValueError(f"asked for {samples} samples, the trajectories hold {total}")
    out, have = [], 0
    for i in rng.permutation(len(trajs)):
        t = trajs[i]
        if have + t.samples >= samples:
            need = samples - have
            # frames up to and including the need-th sample, plus the next frame's state
            idx = np.flatnonzero(np.isfinite(t.z) & np.isfinite(t.u))[need - 1]
            cut = t.head(idx + 2)
            cut.u = cut.u.copy()
            if len(cut.u) == idx + 2:
                cut.u[-1] = np.nan  # the extra frame is there for its state, not as a sample
            out.append(cut)
            return out
        out.append(t)
        have += t.samples
    return out


def total_samples(trajs: list[Trajectory]) -> int:
    return sum(t.samples for t in trajs)


def trajectories_digest(trajs: Sequence[Trajectory]) -> str:
    """Digest of the recorded data itself (every state [m, m/s, rad, rad/s], z [m], u [N], in
    order): the bags' identity as the designs see it, whatever their file names or times."""
    h = hashlib.sha256()
    for t in trajs:
        for a in (t.state, t.z, t.u):
            a = np.ascontiguousarray(a, dtype="<f8")
            h.update(str(a.shape).encode())
            h.update(a.tobytes())
    return h.hexdigest()[:DIGEST_CHARS]
