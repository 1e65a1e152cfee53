"""Model-predictive control on an identified model, the force limit as a constraint (issue 35).

The model is one the cell identified from its own perceived z (sysid/linear_model.LinearModel:
x+ = A x + B u, z = C x, u in N, z in m, period dt). Each control period, on the measurement
z_k [m]:

1. a steady-state Kalman filter corrects the predicted state, x_k = xbar_k + L (z_k - C xbar_k),
   with L from the filter Riccati equation for process noise B w (w of std ``force_noise_n``, a
   force disturbance) and measurement noise of std ``meas_noise_m``;
2. the next N forces minimize

       sum_{i=1}^{N-1} q z_i^2  +  x_N' P x_N  +  sum_{i=0}^{N-1} r u_i^2,   |u_i| <= u_max,

   with z_i = C x_i predicted by the model from x_k and P the solution of the control Riccati
   equation of (A, B, q C'C, r), so that without active constraints the law is the
   infinite-horizon LQ one (u = -K x, LQG with the filter); the states are eliminated (the
   "condensed" QP in the N forces, Maciejowski, Predictive Control with Constraints, 2002,
   Sec. 3.1) and the QP is solved by OSQP, warm-started from the last solution;
3. u_0 is applied and the state predicted, xbar_{k+1} = A x_k + B u_0.

If OSQP does not report a solution in time, the step falls back to the LQ law clipped at the
limit (counted in ``fallbacks``). A saved controller is one JSON file: the model, the weights
and the record of how it was made (cartpole_control/controllers/mpc_<sensor>_l0_<l0>.json).
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass

import numpy as np
import scipy.linalg
import scipy.sparse

from cartpole_sim.cells import DEFAULT_POLE_MODEL, check_same_plant, mpc_file

from cartpole_control.sysid.linear_model import LinearModel


CONTROLLER_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "controllers")


def mpc_path(sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL,
             directory: str = CONTROLLER_DIR) -> str:
    """Where the cell's shipped MPC controller lives (cells.mpc_file)."""
    return os.path.join(directory, mpc_file(sensor, fixation_m, pole_model))


@dataclass(frozen=True)
class MpcWeights:
    """The design parameters: weights of the cost, horizon, and the filter's noise model."""

    q_z: float = 1e2  # weight on z^2 [1/m^2]
    r_u: float = 1.0  # weight on u^2 [1/N^2]
    horizon: int = 20  # N, control periods
    meas_noise_m: float = 1e-3  # std of the perceived z's error [m]
    force_noise_n: float = 1.0  # std of the force disturbance the filter expects [N]

    def __post_init__(self) -> None:
        if not (self.q_z > 0 and self.r_u > 0 and self.meas_noise_m > 0 and self.force_noise_n > 0):
            raise ValueError("q_z, r_u, meas_noise_m and force_noise_n must be > 0")
        if isinstance(self.horizon, bool) or int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"horizon must be a whole number of periods >= 1, got {self.horizon!r}")


def lq_terminal(A: np.ndarray, B: np.ndarray, C: np.ndarray, q_z: float, r_u: float) -> tuple[np.ndarray, np.ndarray]:
    """(P, K) of the infinite-horizon LQ problem sum q z^2 + r u^2, z = C x: P solves the
    discrete Riccati equation with Q = q C'C (plus 1e-9 I, for a model whose C misses a mode),
    K = (r + B'PB)^-1 B'PA, and u = -K x."""
    Q = q_z * C.T @ C + 1e-9 * np.eye(A.shape[0])
    R = np.array([[r_u]])
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return P, K


def kalman_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, force_noise_n: float, meas_noise_m: float) -> np.ndarray:
    """L (n x 1) of the steady-state filter x = xbar + L (z - C xbar), for the noise B w
    (std force_noise_n) on the state and meas_noise_m on z."""
    W = force_noise_n ** 2 * B @ B.T + 1e-12 * np.eye(A.shape[0])
    V = np.array([[meas_noise_m ** 2]])
    S = scipy.linalg.solve_discrete_are(A.T, C.T, W, V)  # covariance of the prediction xbar
    return S @ C.T @ np.linalg.inv(C @ S @ C.T + V)


def condensed(A: np.ndarray, B: np.ndarray, C: np.ndarray, P: np.ndarray, q_z: float, r_u: float,
              horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, F) of the cost as a function of the forces u (N,) from the state x0: cost =
    u'Hu + 2 x0'F'u + const, H = Su'Qbar Su + r I, F = Su'Qbar Sx, with the predictions
    [x_1; ...; x_N] = Sx x0 + Su u and Qbar = blkdiag(q C'C, ..., q C'C, P)."""
    n, N = A.shape[0], int(horizon)
    Sx = np.zeros((N * n, n))
    Su = np.zeros((N * n, N))
    Ai = np.eye(n)
    powers = [np.eye(n)]  # A^0 .. A^(N-1)
    for i in range(N):
        Ai = A @ Ai
        Sx[i * n:(i + 1) * n] = Ai
        if i < N - 1:
            powers.append(Ai)
    for i in range(N):  # x_{i+1} = sum_j A^(i-j) B u_j
        for j in range(i + 1):
            Su[i * n:(i + 1) * n, j] = (powers[i - j] @ B)[:, 0]
    Qbar = scipy.linalg.block_diag(*([q_z * C.T @ C] * (N - 1) + [P]))
    H = Su.T @ Qbar @ Su + r_u * np.eye(N)
    return 0.5 * (H + H.T), Su.T @ Qbar @ Sx


class MpcController:
    """reset()/act(z) MPC on a LinearModel: filter, condensed QP (OSQP), first force."""

    def __init__(self, model: LinearModel, weights: MpcWeights = MpcWeights(), force_limit_n: float = 10.0,
                 time_limit_s: float = 0.010) -> None:
        import osqp

        if model.B.shape[1] != 1 or model.C.shape[0] != 1:
            raise ValueError("the MPC controls one force from one measurement (a SISO model)")
        if not force_limit_n > 0:
            raise ValueError("force_limit_n must be > 0")
        self.model, self.weights, self.limit = model, weights, float(force_limit_n)
        A, B, C = model.A, model.B, model.C
        self.P, self.K = lq_terminal(A, B, C, weights.q_z, weights.r_u)
        self.L = kalman_gain(A, B, C, weights.force_noise_n, weights.meas_noise_m)[:, 0]
        H, self.F = condensed(A, B, C, self.P, weights.q_z, weights.r_u, weights.horizon)
        N = weights.horizon
        self._qp = osqp.OSQP()
        self._qp.setup(P=scipy.sparse.triu(scipy.sparse.csc_matrix(2 * H), format="csc"), q=np.zeros(N),
                       A=scipy.sparse.identity(N, format="csc"), l=-self.limit * np.ones(N),
                       u=self.limit * np.ones(N), verbose=False, polishing=False, warm_starting=True,
                       eps_abs=1e-6, eps_rel=1e-6, max_iter=4000, time_limit=float(time_limit_s))
        self._solved = osqp.SolverStatus.OSQP_SOLVED
        self.xbar = np.zeros(A.shape[0])
        self.solves, self.fallbacks, self.solve_s_max, self.solve_s_total = 0, 0, 0.0, 0.0
        self.last_failure = ""  # OSQP's status of the last step that fell back

    @classmethod
    def from_file(cls, path: str, force_limit_n: float = 10.0, pole_model: str | None = None,
                  time_limit_s: float = 0.010) -> "MpcController":
        """Load a saved controller (save_mpc); with pole_model, refuse (ValueError) one whose
        record names the other plant."""
        return cls(*load_mpc(path, pole_model), force_limit_n, time_limit_s)

    def reset(self) -> None:
        self.xbar[:] = 0.0

    def lqg_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Ac, Bc, Cc, Dc) of the law where no constraint is active, u = Cc xbar + Dc z,
        xbar+ = Ac xbar + Bc z: the filter and the LQ gain (the QP's first force is -K x then)."""
        A, B, C = self.model.A, self.model.B, self.model.C
        L = self.L.reshape(-1, 1)
        AK, IL = A - B @ self.K, np.eye(A.shape[0]) - L @ C
        return AK @ IL, AK @ L, -self.K @ IL, -self.K @ L

    def plan(self, x: np.ndarray) -> np.ndarray:
        """The N forces [N] of the QP from the state x (the LQ law, clipped, if OSQP fails)."""
        t0 = time.perf_counter()
        self._qp.update(q=2 * self.F @ x)
        res = self._qp.solve(raise_error=False)
        dt = time.perf_counter() - t0
        self.solve_s_max, self.solve_s_total = max(self.solve_s_max, dt), self.solve_s_total + dt
        self.solves += 1
        if res.info.status_val != self._solved or res.x is None or not np.all(np.isfinite(res.x)):
            self.fallbacks += 1
            self.last_failure = res.info.status
            return np.clip(np.full(self.weights.horizon, -float(self.K[0] @ x)), -self.limit, self.limit)
        return np.clip(res.x, -self.limit, self.limit)

    def act(self, z_m: float) -> float:
        m = self.model
        x = self.xbar + self.L * (float(z_m) - float(m.C[0] @ self.xbar))
        u = float(self.plan(x)[0])
        self.xbar = m.A @ x + m.B[:, 0] * u
        return u


def load_mpc(path: str, pole_model: str | None = None) -> tuple[LinearModel, MpcWeights]:
    """(model, weights) of a saved controller (save_mpc); with pole_model, refuse (ValueError)
    one whose record names the other plant."""
    with open(path) as f:
        d = json.load(f)
    if pole_model is not None:
        check_same_plant(d, pole_model, path)
    return LinearModel.from_dict(d["model"]), MpcWeights(**d["weights"])


def save_mpc(path: str, model: LinearModel, weights: MpcWeights, record: dict) -> None:
    """Write the controller (its model and weights) and its record as JSON, atomically."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    body = {"model": model.to_dict(), "weights": asdict(weights), **record}
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(body, f, indent=1)
    os.replace(tmp, path)
