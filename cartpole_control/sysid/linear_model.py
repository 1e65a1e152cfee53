"""An identified discrete-time model x+ = A x + B u, z = C x (D = 0), with its provenance."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import control
import numpy as np

from cartpole_sim.plant.model import CONTROL_PERIOD_S


@dataclass
class LinearModel:
    A: np.ndarray  # (n, n)
    B: np.ndarray  # (n, 1), input force [N]
    C: np.ndarray  # (1, n), output z [m]
    dt_s: float = CONTROL_PERIOD_S
    method: str = ""
    provenance: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.A = np.atleast_2d(np.asarray(self.A, float))
        self.B = np.asarray(self.B, float).reshape(self.A.shape[0], -1)
        self.C = np.asarray(self.C, float).reshape(-1, self.A.shape[0])

    def ss(self) -> control.StateSpace:
        return control.ss(self.A, self.B, self.C, np.zeros((self.C.shape[0], self.B.shape[1])), self.dt_s)

    def poles(self) -> np.ndarray:
        return np.sort_complex(np.linalg.eigvals(self.A))

    def zeros(self) -> np.ndarray:
        return np.sort_complex(control.zeros(self.ss()))

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("A", "B", "C"):
            d[k] = getattr(self, k).tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "LinearModel":
        return cls(**{k: d[k] for k in ("A", "B", "C", "dt_s", "method", "provenance") if k in d})

    def save(self, path: str) -> None:
        with open(path, "w") as f:
            json.dump(self.to_dict(), f, indent=1)

    @classmethod
    def load(cls, path: str) -> "LinearModel":
        with open(path) as f:
            return cls.from_dict(json.load(f))
