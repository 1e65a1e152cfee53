"""The MPC controller (cartpole_control/synthesis/mpc.py, issue 35): the condensed cost is the
model's cost, the law is the LQ one where the limit is not active, the limit holds where it is,
and it balances the sim on its linearization."""
import numpy as np
import pytest
import scipy.optimize

from cartpole_sim.plant.simulation import Simulation
from cartpole_control.evaluation.rollout import evaluate
from cartpole_control.synthesis.limits import discrete_plant
from cartpole_control.synthesis.mpc import MpcController, MpcWeights, condensed, lq_terminal, save_mpc
from cartpole_control.sysid.linear_model import LinearModel
from cartpole_perception.estimator import FixationEstimator


def _model(l0=1.0):
    P = discrete_plant(l0)
    return LinearModel(np.asarray(P.A), np.asarray(P.B), np.asarray(P.C), float(P.dt), "zoh")


def test_the_condensed_cost_is_the_cost_of_the_predicted_trajectory():
    m, N, q, r = _model(), 7, 3e3, 0.05
    P, _ = lq_terminal(m.A, m.B, m.C, q, r)
    H, F = condensed(m.A, m.B, m.C, P, q, r, N)
    rng = np.random.default_rng(0)
    for _ in range(3):
        x0, u = rng.normal(size=4) * 0.05, rng.normal(size=N)
        x, cost = x0.copy(), 0.0
        for i in range(N):
            cost += r * u[i] ** 2
            x = m.A @ x + m.B[:, 0] * u[i]
            cost += x @ P @ x if i == N - 1 else q * float(m.C[0] @ x) ** 2
        const = cost - (u @ H @ u + 2 * x0 @ F.T @ u)
        # the rest depends on x0 alone: the same for other forces
        u2 = rng.normal(size=N)
        x, cost2 = x0.copy(), 0.0
        for i in range(N):
            cost2 += r * u2[i] ** 2
            x = m.A @ x + m.B[:, 0] * u2[i]
            cost2 += x @ P @ x if i == N - 1 else q * float(m.C[0] @ x) ** 2
        assert cost2 - (u2 @ H @ u2 + 2 * x0 @ F.T @ u2) == pytest.approx(const, rel=1e-8, abs=1e-10)


def test_without_an_active_limit_the_first_force_is_the_lq_law():
    m = _model()
    for N in (1, 5, 30):
        ctrl = MpcController(m, MpcWeights(horizon=N), force_limit_n=1e6)
        x = np.array([0.01, -0.02, 0.005, 0.01])
        assert ctrl.plan(x)[0] == pytest.approx(-float(ctrl.K[0] @ x), rel=1e-4, abs=1e-6)


def test_an_active_limit_is_held_and_the_plan_is_the_bounded_optimum():
    m, N = _model(), 6
    w = MpcWeights(horizon=N)
    ctrl = MpcController(m, w, force_limit_n=2.0)
    x = np.array([0.2, 0.5, 0.1, 0.4])  # far enough out that the LQ law asks for more than 2 N
    assert abs(float(ctrl.K[0] @ x)) > 2.0
    plan = ctrl.plan(x)
    assert np.all(np.abs(plan) <= 2.0 + 1e-9) and ctrl.fallbacks == 0
    H, F = condensed(m.A, m.B, m.C, ctrl.P, w.q_z, w.r_u, N)
    ref = scipy.optimize.minimize(lambda u: u @ H @ u + 2 * x @ F.T @ u, np.zeros(N),
                                  jac=lambda u: 2 * H @ u + 2 * F @ x, bounds=[(-2.0, 2.0)] * N,
                                  method="L-BFGS-B", options={"ftol": 1e-15, "gtol": 1e-12})
    assert np.allclose(plan, ref.x, atol=1e-3)


def test_mpc_on_the_linearization_balances_true_z_and_solves_fast(tmp_path):
    m = _model(1.0)
    path = tmp_path / "mpc_true_l0_1.00.json"
    save_mpc(str(path), m, MpcWeights(), {"pole_model": "point_mass", "fixation": 1.0})
    ctrl = MpcController.from_file(str(path), pole_model="point_mass", time_limit_s=1.0)
    res = evaluate(Simulation(fixation_m=1.0, seed=0), ctrl, FixationEstimator("true", 1.0), 5)
    assert res["mean_reward"] == 500.0
    assert (ctrl.fallbacks, ctrl.last_failure, ctrl.solves) == (0, "", 2500)
    # the mean is what load on the machine does not move much; the realtime check measures the worst
    assert ctrl.solve_s_total / ctrl.solves < 0.002
    with pytest.raises(ValueError, match="uniform_rod"):
        MpcController.from_file(str(path), pole_model="uniform_rod")


def test_bad_weights_are_refused():
    with pytest.raises(ValueError, match="horizon"):
        MpcWeights(horizon=0)
    with pytest.raises(ValueError, match="> 0"):
        MpcWeights(q_z=-1)


def test_the_lqg_matrices_are_the_controller_where_no_limit_is_active():
    """Fed the same z, the state-space form (lqg_matrices) and act() give the same forces while
    the forces stay inside the limit."""
    ctrl = MpcController(_model(), MpcWeights(), force_limit_n=1e6)
    Ac, Bc, Cc, Dc = ctrl.lqg_matrices()
    xc = np.zeros(4)
    ctrl.reset()
    for z in 0.01 * np.sin(np.arange(30) / 3.0):
        u_ss = float(Cc[0] @ xc + Dc[0, 0] * z)
        xc = Ac @ xc + Bc[:, 0] * z
        assert ctrl.act(z) == pytest.approx(u_ss, rel=1e-4, abs=1e-7)
