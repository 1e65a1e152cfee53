"""The gain-scheduled (piecewise-linear) LQ controller (synthesis/scheduled_lq.py, issue 35,
item 1a): each gain's ellipsoid keeps its law inside the limit and is invariant for the model,
the gain rises as the state converges, one gain is the LQ law, and switching never moves the
state estimate."""
import numpy as np
import pytest

from cartpole_control.synthesis.limits import discrete_plant
from cartpole_control.synthesis.mpc import MpcController, MpcWeights, lq_terminal
from cartpole_control.synthesis.scheduled_lq import Schedule, ScheduledLqController, gain_family, nested
from cartpole_control.sysid.linear_model import LinearModel

WEIGHTS = MpcWeights(q_z=1e2, r_u=1.0, meas_noise_m=1e-4)


def _model(l0=1.0):
    P = discrete_plant(l0)
    return LinearModel(np.asarray(P.A), np.asarray(P.B), np.asarray(P.C), float(P.dt), "zoh")


def test_on_each_ellipsoid_the_law_is_inside_the_limit_and_the_ellipsoid_is_invariant():
    m = _model()
    Ks, Ps, rho = gain_family(m.A, m.B, m.C, WEIGHTS.q_z, WEIGHTS.r_u, Schedule(gains=5), 10.0)
    assert nested(Ps, rho) and np.all(np.diff(rho) > 0)
    rng = np.random.default_rng(0)
    for K, P, r in zip(Ks, Ps, rho):
        # the boundary point where the law reaches the limit: |K x| = 10 N exactly
        x_star = np.linalg.solve(P, K.T)[:, 0] * np.sqrt(r / float((K @ np.linalg.solve(P, K.T))[0, 0]))
        assert float(x_star @ P @ x_star) == pytest.approx(r) and abs(float(K[0] @ x_star)) == pytest.approx(10.0)
        for _ in range(50):  # random points of the ellipsoid stay in it under the unsaturated law
            x = rng.normal(size=4)
            x *= np.sqrt(r / float(x @ P @ x)) * rng.uniform(0, 1)
            assert abs(float(K[0] @ x)) <= 10.0 + 1e-9
            x1 = (m.A - m.B @ K) @ x
            assert float(x1 @ P @ x1) <= float(x @ P @ x) + 1e-12


def test_from_far_the_gain_rises_as_the_model_state_converges_and_the_force_stays_bounded():
    m = _model()
    ctrl = ScheduledLqController(m, WEIGHTS, Schedule(gains=6))
    x = 0.9 * np.linalg.solve(ctrl.P[-1], ctrl.K[-1].T)[:, 0]
    x *= np.sqrt(ctrl.rho[-1] / float(x @ ctrl.P[-1] @ x))  # inside the softest ellipsoid only
    assert ctrl.gain_index(x) == 5
    gains = []
    for _ in range(400):  # full state: the law itself, without the filter
        j = ctrl.gain_index(x)
        u = -float(ctrl.K[j][0] @ x)
        assert abs(u) <= 10.0 + 1e-9
        gains.append(j)
        x = m.A @ x + m.B[:, 0] * u
    assert all(a >= b for a, b in zip(gains, gains[1:])) and gains[-1] == 0  # monotone, to the highest gain
    assert np.linalg.norm(x) < 1e-3


def test_one_gain_is_the_lqg_law_of_the_mpc_where_no_limit_is_active():
    m = _model()
    one = ScheduledLqController(m, WEIGHTS, Schedule(gains=1))
    mpc = MpcController(m, WEIGHTS)
    _, K = lq_terminal(m.A, m.B, m.C, WEIGHTS.q_z, WEIGHTS.r_u)
    assert np.allclose(one.K[0], K) and np.allclose(one.L, mpc.L)
    rng = np.random.default_rng(1)
    for z in 1e-4 * rng.normal(size=30):  # small measurements: neither saturates
        assert one.act(z) == pytest.approx(mpc.act(z), abs=1e-6)


def test_a_switch_changes_the_gain_not_the_state_estimate():
    m = _model()
    ctrl = ScheduledLqController(m, WEIGHTS, Schedule(gains=6))
    ref = ScheduledLqController(m, WEIGHTS, Schedule(gains=1))  # the same filter, never switching
    rng = np.random.default_rng(2)
    for z in np.concatenate([0.05 * rng.normal(size=20), 1e-4 * rng.normal(size=40)]):
        u = ctrl.act(z)
        x = ref.xbar + ref.L * (z - float(m.C[0] @ ref.xbar))
        ref.xbar = m.A @ x + m.B[:, 0] * u  # the reference filter fed the same applied force
        assert np.allclose(ctrl.xbar, ref.xbar)
    assert ctrl.switches > 0 and ctrl.steps_per_gain.sum() == 60


def test_bad_schedules_are_refused():
    with pytest.raises(ValueError, match="gains"):
        Schedule(gains=0)
    with pytest.raises(ValueError, match="ratio"):
        Schedule(ratio=1.0)
    with pytest.raises(ValueError, match="force_limit"):
        ScheduledLqController(_model(), WEIGHTS, force_limit_n=0.0)
