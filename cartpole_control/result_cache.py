"""The control report's cache: the project's result store under runs/control/, and the digest
of recorded data its keys use.

The store, the code and file digests and the key form are cartpole_sim/result_store.py (the
sweep keeps its cells in the same store); they are named here too (``ResultCache`` is that
``ResultStore``) because the modules whose code keys the cached designs import them from here,
and an import edit there would change their digest and invalidate hours of designs. Here:
the cache's directory (gitignored) and ``trajectories_digest``, the identity of recorded bags
as the designs see them.
"""
from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence

import numpy as np

from cartpole_sim.result_store import DIGEST_CHARS, REPO_ROOT
from cartpole_sim.result_store import ResultStore as ResultCache  # noqa: F401 (named here, see above)
from cartpole_sim.result_store import cache_key, combine, file_digest, source_digest, source_files  # noqa: F401

from .sysid.trajectories import Trajectory

CACHE_DIR = os.path.join(REPO_ROOT, "runs", "control")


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
