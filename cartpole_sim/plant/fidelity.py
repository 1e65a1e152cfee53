"""Fidelity of the simulator to the analytic model: fit (A, B) to simulated transitions.

The fit is ordinary least squares of x_{k+1} on [x_k, u_k] over short runs near upright under
small random forces. It is compared with the exact zero-order-hold discretization of the
analytic linearization (model.zoh_discretization), which is what a finely integrated sim
with the force held over each period realises.
"""
from __future__ import annotations

import numpy as np

from cartpole_sim.plant.model import unstable_rate_1_s, zoh_discretization
from cartpole_sim.plant.physics import CartpoleWorld


def fit_transition_model(world: CartpoleWorld, seed: int = 0, runs: int = 40, steps: int = 10,
                         state_range: float = 0.01, force_range_n: float = 1.0):
    """Least-squares (A, B) from `runs` runs of `steps` transitions each."""
    rng = np.random.default_rng(seed)
    rows, targets = [], []
    for _ in range(runs):
        x = world.reset(rng.uniform(-state_range, state_range, 4))
        for _ in range(steps):
            u = rng.uniform(-force_range_n, force_range_n)
            x_next = world.step(u)
            rows.append(np.append(x, u))
            targets.append(x_next)
            x = x_next
    theta, *_ = np.linalg.lstsq(np.array(rows), np.array(targets), rcond=None)
    AB = theta.T
    return AB[:, :4], AB[:, 4:]


def fidelity_report(world: CartpoleWorld, seed: int = 0) -> dict:
    """Compare the fitted (A, B) with the analytic ZOH map.

    Returns the fitted and analytic unstable-pole rates ln(lambda)/tau [1/s], their relative
    error, and the worst entry error of [A B] relative to its scale, where the scale of an
    entry is the largest analytic magnitude in its column (so an entry that is structurally
    tiny, such as the tau^2/2 position response, is judged against the column it lives in).
    """
    params = world.params
    tau = params.control_period_s
    A_fit, B_fit = fit_transition_model(world, seed=seed)
    A_ref, B_ref = zoh_discretization(params)
    fit, ref = np.hstack([A_fit, B_fit]), np.hstack([A_ref, B_ref])
    scale = np.abs(ref).max(axis=0, keepdims=True)
    rel_entry = np.abs(fit - ref) / scale
    rate_fit = float(np.log(np.max(np.abs(np.linalg.eigvals(A_fit)))) / tau)
    rate_ref = unstable_rate_1_s(params)
    return {
        "pole_model": params.pole_model,
        "rate_fit_1_s": rate_fit,
        "rate_analytic_1_s": rate_ref,
        "rate_rel_error": abs(rate_fit - rate_ref) / rate_ref,
        "entry_rel_error_max": float(rel_entry.max()),
        "entry_rel_error": rel_entry.tolist(),
        "A_fit": A_fit.tolist(),
        "B_fit": B_fit.ravel().tolist(),
    }
