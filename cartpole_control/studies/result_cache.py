"""The control report's cache: the project's result store under runs/control/.

The store, the code and file digests and the key form are cartpole_sim/result_store.py (the
sweep keeps its cells in the same store); they are named here too (``ResultCache`` is that
``ResultStore``) because the modules whose code keys the cached designs import them from here,
and an import edit there would change their digest and invalidate hours of designs. Here:
the cache's directory (gitignored); ``trajectories_digest``, the identity of recorded bags as the
designs see them, is sysid/trajectories.py's.
"""
from __future__ import annotations

import os

from cartpole_sim.result_store import REPO_ROOT
from cartpole_sim.result_store import ResultStore as ResultCache  # noqa: F401 (named here, see above)
from cartpole_sim.result_store import cache_key, combine, file_digest, source_digest, source_files  # noqa: F401

CACHE_DIR = os.path.join(REPO_ROOT, "runs", "control")
