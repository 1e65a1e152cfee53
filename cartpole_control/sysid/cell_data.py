"""A cell's recorded identification data (bags/sysid/<cell>/), loaded once, with its identity.

The bags are written by scripts/collect_sysid.py, one directory per cell named by
cartpole_sim/cells.cell_name (``<sensor>_l0_<l0>`` and ``..._rod`` for the uniform rod).
A report or a synthesis needs its cells before it computes anything: ``missing_cells`` and
``collect_command`` say which are absent and the command that records them, so a run without
data stops with that message instead of writing empty results.
"""
from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass

from cartpole_sim.cells import DEFAULT_POLE_MODEL, cell_name

from cartpole_sim.result_store import REPO_ROOT
from cartpole_control.sysid.trajectories import trajectories_digest
from cartpole_control.sysid.trajectories import Trajectory, from_bags, total_samples

SYSID_ROOT = os.path.join(REPO_ROOT, "bags", "sysid")


class MissingData(FileNotFoundError):
    """Cells that were not recorded; the message names the command that records them."""

    def __init__(self, root: str, cells: list[tuple[str, float]], pole_model: str = DEFAULT_POLE_MODEL) -> None:
        self.cells = cells
        names = ", ".join(cell_name(s, f, pole_model) for s, f in cells)
        super().__init__(f"no recorded data for {names} under {root}: run {collect_command(cells, pole_model)}")


@dataclass(frozen=True)
class CellData:
    """The trajectories of one cell and the digest of their content (result_cache)."""

    path: str
    trajs: list[Trajectory]
    digest: str

    @property
    def samples(self) -> int:
        return total_samples(self.trajs)


def cell_dir(root: str, sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """bags/sysid/<cell>/ under `root`."""
    return os.path.join(root, cell_name(sensor, fixation_m, pole_model))


_LOADED: dict[tuple[str, str, float, str], CellData] = {}


def load_cell(root: str, sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL) -> CellData:
    """The cell's data (loaded once per process); FileNotFoundError if it was not recorded."""
    key = (os.path.abspath(root), sensor, float(fixation_m), pole_model)
    if key not in _LOADED:
        path = cell_dir(root, sensor, fixation_m, pole_model)
        if not os.path.isdir(path):
            raise MissingData(root, [(sensor, float(fixation_m))], pole_model)
        trajs = from_bags([path])
        _LOADED[key] = CellData(path, trajs, trajectories_digest(trajs))
    return _LOADED[key]


def missing_cells(root: str, cells: Iterable[tuple[str, float]],
                  pole_model: str = DEFAULT_POLE_MODEL) -> list[tuple[str, float]]:
    """The (sensor, l0) of `cells` with no directory under `root`, in order, without repeats."""
    out = []
    for sensor, f in cells:
        if (sensor, f) not in out and not os.path.isdir(cell_dir(root, sensor, f, pole_model)):
            out.append((sensor, f))
    return out


def require_cells(root: str, cells: Iterable[tuple[str, float]], pole_model: str = DEFAULT_POLE_MODEL) -> None:
    """MissingData naming every absent cell of `cells` and the command recording them."""
    missing = missing_cells(root, cells, pole_model)
    if missing:
        raise MissingData(root, missing, pole_model)


def collect_command(cells: Iterable[tuple[str, float]], pole_model: str = DEFAULT_POLE_MODEL) -> str:
    """The scripts/collect_sysid.py command recording `cells` (every sensor at every l0 named)."""
    cells = list(cells)
    sensors = list(dict.fromkeys(s for s, _ in cells))
    fixations = list(dict.fromkeys(float(f) for _, f in cells))
    flag = "" if pole_model == DEFAULT_POLE_MODEL else f" --pole-model {pole_model}"
    return (f"python scripts/collect_sysid.py --fixations {' '.join(f'{f:g}' for f in fixations)} "
            f"--sensors {' '.join(sensors)}{flag}")
