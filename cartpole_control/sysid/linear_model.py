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

    def with_input_delay(self, periods: int) -> "LinearModel":
        """The model of the same plant driven d periods late, z^-d P: d more states, a shift
        register on the force (delay_augment)."""
        A, B, C, _ = delay_augment(self.A, self.B, self.C, periods, D=np.zeros((self.C.shape[0], self.B.shape[1])))
        return LinearModel(A, B, C, self.dt_s, self.method, {**self.provenance, "input_delay": int(periods)})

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


def delay_augment(A: np.ndarray, B: np.ndarray, C: np.ndarray, periods: int,
                  D: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """(A, B, C) of x+ = A x + B u_{k-d}, y = C x (+ D u_{k-d}), in the state
    [x; u_{k-1}; ...; u_{k-d}]: the input delayed d whole periods (for a SISO system the same
    transfer function z^-d P as a delayed output). With D given, returns (A, B, C, D) with the
    feedthrough moved onto the oldest force (the new D is 0 for d >= 1). d = 0 returns the
    matrices as they are."""
    if isinstance(periods, bool) or int(periods) != periods or periods < 0:
        raise ValueError(f"delay must be a whole number of periods >= 0, got {periods!r}")
    A, B, C = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C))
    d, n, m = int(periods), A.shape[0], B.shape[1]
    D = np.zeros((C.shape[0], m)) if D is None else np.atleast_2d(np.asarray(D, float))
    if d == 0:
        return (A, B, C) if D is None else (A, B, C, D)
    Ad = np.zeros((n + d * m, n + d * m))
    Ad[:n, :n] = A
    Ad[:n, n + (d - 1) * m:] = B  # the oldest force in the register drives the plant
    for i in range(1, d):  # u_{k-i} moves one slot down each period
        Ad[n + i * m:n + (i + 1) * m, n + (i - 1) * m:n + i * m] = np.eye(m)
    Bd = np.zeros((n + d * m, m))
    Bd[n:n + m] = np.eye(m)
    Cd = np.hstack([C, np.zeros((C.shape[0], (d - 1) * m)), D])
    return Ad, Bd, Cd, np.zeros_like(D)
