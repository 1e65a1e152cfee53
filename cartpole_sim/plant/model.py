"""Analytic cartpole model: parameters, linearization and its discretizations.

The paper's equations of motion (Sec. 2), for a cart of mass M on a frictionless track and a
pole hinged on it, pushed by a horizontal force u [N]::

    (M + m) h'' + m lc (theta'' cos(theta) - theta'^2 sin(theta)) = u
    (I + m lc^2) theta'' + m lc h'' cos(theta) - m g lc sin(theta) = 0
    z = h + l0 sin(theta)

h [m] is the cart position, theta [rad] the pole angle from upright (positive tips the pole
towards +h), lc [m] the distance from the hinge to the pole's centre of mass and I [kg m^2] the
pole's inertia about its centre of mass. The paper's pole is a point mass at the tip
(lc = l, I = 0), where the second equation reduces to m (h'' cos theta + l theta'' - g sin theta) = 0;
the uniform rod (lc = l/2, I = m l^2 / 12) is what the original code's PyBullet world simulated.

State x = [h, h', theta, theta'] in (m, m/s, rad, rad/s); output z [m], the depth of the
fixation point at height l0 on the pole.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

POLE_MODELS = ("point_mass", "uniform_rod")
# tau [s]: the loop's period, 50 Hz (paper Sec. 3.1): one frame, one force. Its one home: every
# default period, dt and frame spacing in the project is this constant.
CONTROL_PERIOD_S = 0.02


@dataclass(frozen=True)
class CartpoleParams:
    """Physical constants of the cartpole (SI units)."""

    cart_mass_kg: float = 1.0
    pole_mass_kg: float = 0.1
    pole_length_m: float = 1.0
    gravity_m_s2: float = 9.81
    pole_model: str = "point_mass"
    force_limit_n: float = 10.0
    control_period_s: float = CONTROL_PERIOD_S
    # Share of each control period the commanded force acts for, from the period's start. 1.0
    # holds it over the period (the project's plant). 0.2 is the paper's code's actuator
    # (jingxixu/rl-vs-control, cartpole_env.py: TORQUE_CONTROL set once, then 5 stepSimulation
    # calls of 1/240 s, of which it acts for the first; docs/rod.md): a fifth of the impulse.
    force_duty: float = 1.0

    def __post_init__(self) -> None:
        if self.pole_model not in POLE_MODELS:
            raise ValueError(f"pole_model must be one of {POLE_MODELS}, got {self.pole_model!r}")
        for name in ("cart_mass_kg", "pole_mass_kg", "pole_length_m", "gravity_m_s2",
                     "force_limit_n", "control_period_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 0.0 < self.force_duty <= 1.0:
            raise ValueError(f"force_duty must be in (0, 1], got {self.force_duty!r}")

    @property
    def pole_com_m(self) -> float:
        """Distance from the hinge to the pole's centre of mass [m]."""
        return self.pole_length_m if self.pole_model == "point_mass" else self.pole_length_m / 2

    @property
    def pole_inertia_com_kgm2(self) -> float:
        """Pole inertia about its centre of mass, perpendicular to the pole [kg m^2]."""
        if self.pole_model == "point_mass":
            return 0.0
        return self.pole_mass_kg * self.pole_length_m**2 / 12.0

    def with_(self, **changes) -> "CartpoleParams":
        return replace(self, **changes)


def check_fixation(fixation_m: float, params: CartpoleParams = CartpoleParams()) -> float:
    """Return l0 as a float, or raise ValueError unless 0 < l0 <= l."""
    l0 = float(fixation_m)
    if not (0.0 < l0 <= params.pole_length_m):
        raise ValueError(f"fixation l0 must be in (0, {params.pole_length_m}] m, got {fixation_m!r}")
    return l0


def continuous_linearization(params: CartpoleParams = CartpoleParams()):
    """(A, B) of the equations of motion linearized about upright, x' = A x + B u."""
    M, m, g = params.cart_mass_kg, params.pole_mass_kg, params.gravity_m_s2
    lc, inertia = params.pole_com_m, params.pole_inertia_com_kgm2
    # Mass matrix [[M+m, m lc], [m lc, I + m lc^2]] [h''; theta''] = [u; m g lc theta].
    mass = np.array([[M + m, m * lc], [m * lc, inertia + m * lc**2]])
    inv = np.linalg.inv(mass)
    d_theta = inv @ np.array([0.0, m * g * lc])  # accelerations per radian of tilt
    d_u = inv @ np.array([1.0, 0.0])  # accelerations per newton
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 2], A[3, 2] = d_theta
    B = np.array([[0.0], [d_u[0]], [0.0], [d_u[1]]])
    return A, B


def output_matrix(fixation_m: float) -> np.ndarray:
    """C of the linearized output z = h + l0 theta (the paper's C = [1, 0, l0, 0])."""
    return np.array([[1.0, 0.0, float(fixation_m), 0.0]])


def zoh_discretization(params: CartpoleParams = CartpoleParams(), period_s: float | None = None):
    """Exact zero-order-hold discretization (Ad, Bd) of the linearization.

    This is the map the simulator realises: it integrates finely inside each control period
    while holding the force constant (for the first params.force_duty of the period, zero
    after: Bd = e^(A (1 - d) tau) int_0^(d tau) e^(A s) ds B).
    """
    from scipy.linalg import expm  # here: scipy.linalg costs every node 0.3 s of start-up

    A, B = continuous_linearization(params)
    tau = params.control_period_s if period_s is None else period_s
    n = A.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = A, B
    on = params.force_duty * tau
    e = expm(block * on)
    return expm(A * tau), expm(A * (tau - on)) @ e[:n, n:]


def euler_discretization(params: CartpoleParams = CartpoleParams(), period_s: float | None = None):
    """Forward-Euler discretization (I + tau A, tau B): the paper's Sec. 2 model."""
    A, B = continuous_linearization(params)
    tau = params.control_period_s if period_s is None else period_s
    return np.eye(4) + tau * A, tau * B


def unstable_rate_1_s(params: CartpoleParams = CartpoleParams()) -> float:
    """Largest real eigenvalue of the continuous linearization [1/s].

    Point mass: sqrt((M + m) g / (M l)), about 3.285 1/s for the paper's constants.
    """
    A, _ = continuous_linearization(params)
    return float(np.max(np.linalg.eigvals(A).real))
