"""Gain-scheduled LQ control under the force limit: piecewise-linear LQ (issue 35, item 1a).

Wredenhagen and Belanger, "Piecewise-linear LQ control for systems with input constraints",
Automatica 30(3), 1994. On an identified model x+ = A x + B u, z = C x (u in N, z in m):

- a family of LQ gains K_j for the cost sum q z^2 + r_j u^2 with r_j = r_0 ratio^j, j = 0..J-1
  (r_0 the most aggressive), each with its Riccati solution P_j;
- for each gain the largest ellipsoid E_j = {x : x' P_j x <= rho_j} on which the law stays
  inside the limit, rho_j = u_max^2 / (K_j P_j^-1 K_j'). x' P_j x decreases along the
  unsaturated loop of the model, so E_j is invariant for it and the law never saturates there;
- each period the most aggressive gain whose ellipsoid holds the state estimate is applied
  (outside every ellipsoid: the softest gain, clipped at the limit). As the state converges it
  enters ever smaller ellipsoids and the gain rises: high gain near the equilibrium, low gain
  far from it, where a single linear law would saturate.

The state comes from one steady-state Kalman filter of the model (synthesis/mpc.kalman_gain)
fed the force actually applied, so every gain acts on the same estimate: switching changes the
gain, never the state (bumpless), and saturation cannot wind the estimate up. The model, the
filter's noise and q are those of the cell's MPC controller (cartpole_control/controllers/
mpc_<cell>.json, identified from the cell's own perceived z), so both controllers are made from
the same samples.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cartpole_control.synthesis.mpc import MpcWeights, kalman_gain, load_mpc, lq_terminal
from cartpole_control.sysid.linear_model import LinearModel


@dataclass(frozen=True)
class Schedule:
    """The gain family: `gains` LQ gains, control weights r_u * ratio^j."""

    gains: int = 6
    ratio: float = 10.0

    def __post_init__(self) -> None:
        if isinstance(self.gains, bool) or int(self.gains) != self.gains or self.gains < 1:
            raise ValueError(f"gains must be a whole number >= 1, got {self.gains!r}")
        if not self.ratio > 1:
            raise ValueError(f"ratio must be > 1, got {self.ratio!r}")


def gain_family(A: np.ndarray, B: np.ndarray, C: np.ndarray, q_z: float, r_u: float, schedule: Schedule,
                force_limit_n: float) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """([K_j] (1 x n each), [P_j], rho (J,)) of the family, most aggressive first."""
    Ks, Ps, rho = [], [], []
    for j in range(int(schedule.gains)):
        P, K = lq_terminal(A, B, C, q_z, r_u * schedule.ratio ** j)
        Ks.append(K)
        Ps.append(P)
        rho.append(force_limit_n ** 2 / float((K @ np.linalg.solve(P, K.T))[0, 0]))
    return Ks, Ps, np.array(rho)


def nested(Ps: list[np.ndarray], rho: np.ndarray) -> bool:
    """Whether each ellipsoid lies inside the next (the scheme's assumption): E_j in E_{j+1}
    iff P_{j+1} / rho_{j+1} <= P_j / rho_j (as quadratic forms)."""
    for j in range(len(Ps) - 1):
        gap = Ps[j] / rho[j] - Ps[j + 1] / rho[j + 1]
        if np.min(np.linalg.eigvalsh(0.5 * (gap + gap.T))) < -1e-9 * np.max(np.abs(Ps[j] / rho[j])):
            return False
    return True


class ScheduledLqController:
    """reset()/act(z): the filter, the most aggressive admissible gain, the applied force."""

    def __init__(self, model: LinearModel, weights: MpcWeights = MpcWeights(), schedule: Schedule = Schedule(),
                 force_limit_n: float = 10.0) -> None:
        if model.B.shape[1] != 1 or model.C.shape[0] != 1:
            raise ValueError("the controller drives one force from one measurement (a SISO model)")
        if not force_limit_n > 0:
            raise ValueError("force_limit_n must be > 0")
        self.model, self.weights, self.schedule, self.limit = model, weights, schedule, float(force_limit_n)
        A, B, C = model.A, model.B, model.C
        self.K, self.P, self.rho = gain_family(A, B, C, weights.q_z, weights.r_u, schedule, self.limit)
        self.L = kalman_gain(A, B, C, weights.force_noise_n, weights.meas_noise_m)[:, 0]
        self.xbar = np.zeros(A.shape[0])
        self.active = len(self.K) - 1
        self.switches = 0
        self.steps_per_gain = np.zeros(len(self.K), dtype=int)
        self.saturated = 0  # steps outside every ellipsoid (the softest gain, clipped)

    @classmethod
    def from_mpc_file(cls, path: str, schedule: Schedule = Schedule(), force_limit_n: float = 10.0,
                      pole_model: str | None = None) -> "ScheduledLqController":
        """The cell's MPC model, filter noise and weights (synthesis/mpc.save_mpc's file); with
        pole_model, refuse (ValueError) a file made for the other plant."""
        model, weights = load_mpc(path, pole_model)
        return cls(model, weights, schedule, force_limit_n)

    def reset(self) -> None:
        self.xbar[:] = 0.0
        self.active = len(self.K) - 1

    def gain_index(self, x: np.ndarray) -> int:
        """The most aggressive j with x in E_j; the softest if none holds x."""
        for j, (P, rho) in enumerate(zip(self.P, self.rho)):
            if float(x @ P @ x) <= rho:
                return j
        return len(self.K) - 1

    def act(self, z_m: float) -> float:
        m = self.model
        x = self.xbar + self.L * (float(z_m) - float(m.C[0] @ self.xbar))
        j = self.gain_index(x)
        self.switches += int(j != self.active)
        self.active = j
        self.steps_per_gain[j] += 1
        u_lin = -float(self.K[j][0] @ x)
        self.saturated += int(abs(u_lin) > self.limit)
        u = float(np.clip(u_lin, -self.limit, self.limit))
        self.xbar = m.A @ x + m.B[:, 0] * u
        return u
