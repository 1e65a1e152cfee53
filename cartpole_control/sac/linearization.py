"""SAC's local linear controller: the Jacobian of a policy's action at the upright equilibrium.

A shipped SAC policy maps the last H estimates z [m] (newest last) and, where it reads them, its
own last K forces [N] to a force u = limit * tanh(actor mean) [N] (SacController.act, before the
clip). At the upright equilibrium (z = 0 for every sample, no force: z = h + l0 sin(theta),
cartpole_sim/plant/fixation.py) its first-order expansion is an LTI controller, FIR in z with
feedback through the past forces (issue 34):

    u_k = u0 + sum_{i=0}^{H-1} g_i z_{k-i} + sum_{j=1}^{K} f_j u_{k-j},
    g_i = du/dz_{k-i} [N/m],  f_j = du/du_{k-j} [N/N],  u0 = the action at the equilibrium [N].

As a transfer function K(q) = (sum_i g_i q^-i) / (1 - sum_j f_j q^-j); ``as_state_space``
realizes it with the z and force shift registers as its H - 1 + K states, in the convention of
the H-infinity controllers (u = K y, hinf.HinfController), so the same closed-loop figures
(synthesis/loop_figures.py) apply to both. The gradients come from torch's autograd through the
actor (``local_controller``); ``finite_difference_gains`` is the check (central differences).
The offset u0 is reported, not part of K: a policy whose u0 is not 0 holds its equilibrium off
the upright rest.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from cartpole_control.sac.policy import SacController


@dataclass(frozen=True)
class LocalController:
    """g (H,) [N/m], g[i] the gain on z_{k-i}; f (K,) [N/N], f[j-1] the gain on u_{k-j}; u0 [N];
    the control period dt [s]."""

    g: np.ndarray
    f: np.ndarray
    u0: float
    dt: float

    def state_space(self) -> control.StateSpace:
        return as_state_space(self.g, self.f, self.dt)


def _action(ctrl: SacController, z_newest_last, u_newest_last_n):
    """The policy's force [N] (before the clip) as a torch function of its two histories
    (newest last: the order of ZHistory and ForceHistory)."""
    z = z_newest_last.reshape(1, -1).float()
    obs = {"z": z} if ctrl.dict_obs else z
    if ctrl.forces is not None:
        obs["u"] = (u_newest_last_n / ctrl.limit).reshape(1, -1).float()
    return ctrl.limit * ctrl.model.actor(obs, deterministic=True).reshape(-1)[0]


def local_controller(ctrl: SacController, dt: float = 0.02) -> LocalController:
    """g, f and u0 of `ctrl`'s policy at the equilibrium (every z 0, every past force 0), by
    autograd."""
    torch = ctrl.torch
    h = ctrl.history.buf.shape[0]
    k = ctrl.forces.buf.shape[0] if ctrl.forces is not None else 0
    z = torch.zeros(h, dtype=torch.float64, requires_grad=True)
    u = torch.zeros(k, dtype=torch.float64, requires_grad=True)
    with torch.enable_grad():
        a = _action(ctrl, z, u)
        grads = torch.autograd.grad(a, [z, u] if k else [z], allow_unused=True)
    gz = grads[0].detach().numpy()[::-1].copy()  # newest first: g[i] on z_{k-i}
    gu = grads[1].detach().numpy()[::-1].copy() if k else np.zeros(0)  # gu[j-1] on u_{k-j}
    return LocalController(gz, gu, float(a.detach()), float(dt))


def finite_difference_gains(ctrl: SacController, step_z_m: float = 1e-7, step_u_n: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """(g, f) by central differences of the policy's action at the equilibrium (the check of
    ``local_controller``)."""
    torch = ctrl.torch
    h = ctrl.history.buf.shape[0]
    k = ctrl.forces.buf.shape[0] if ctrl.forces is not None else 0

    def act(z, u):
        with torch.no_grad():
            return float(_action(ctrl, torch.as_tensor(z), torch.as_tensor(u)))

    z0, u0 = np.zeros(h), np.zeros(k)
    g = np.empty(h)
    for i in range(h):  # i = 0: the newest sample
        e = np.zeros(h)
        e[h - 1 - i] = step_z_m
        g[i] = (act(z0 + e, u0) - act(z0 - e, u0)) / (2 * step_z_m)
    f = np.empty(k)
    for j in range(k):
        e = np.zeros(k)
        e[k - 1 - j] = step_u_n
        f[j] = (act(z0, u0 + e) - act(z0, u0 - e)) / (2 * step_u_n)
    return g, f


def as_state_space(g, f, dt: float) -> control.StateSpace:
    """K: z -> u for u_k = sum_i g_i z_{k-i} + sum_j f_j u_{k-j}, with the state
    x_k = (z_{k-1}, ..., z_{k-H+1}, u_{k-1}, ..., u_{k-K}): u_k = C x_k + D z_k, D = g_0."""
    g, f = np.asarray(g, float).ravel(), np.asarray(f, float).ravel()
    h, k = len(g), len(f)
    nz, n = h - 1, h - 1 + k
    C = np.concatenate([g[1:], f]).reshape(1, n)
    D = np.array([[g[0]]])
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    if nz:
        B[0, 0] = 1.0  # z_k enters the z register
        A[1:nz, 0:nz - 1] = np.eye(nz - 1)
    if k:
        A[nz] = C[0]  # u_k = C x_k + D z_k enters the force register
        B[nz, 0] = D[0, 0]
        A[nz + 1:, nz:n - 1] = np.eye(k - 1)
    if n == 0:
        return control.ss([], [], [], D, dt)
    return control.ss(A, B, C, D, dt)
