"""ARXHK's two variants (cartpole_control/sysid/arxhk.py) on the sim's own ZOH linearization:
Appendix B as written ("appendix_b") and the plant-Markov-parameter route ("okid").

Every tolerance below is a measured figure with a margin, stated beside the assertion; where
a variant fails, the test pins the failure and its cause rather than hiding it
(reports/control/arxhk_study.md has the study)."""

import control
import numpy as np
import pytest

from cartpole_control.sysid import arxhk
from cartpole_control.sysid.linear_model import LinearModel
from test_sysid import linear_episodes, truth


def observer(fixation_m: float, pole: float):
    """The linearization's observer gain L placing A - L C at pole, pole + 0.01, ... (Ackermann)."""
    t = truth(fixation_m)
    L = np.asarray(control.acker(t.A.T, t.C.T, [pole + 0.01 * k for k in range(4)])).reshape(4, 1)
    return t, L


def exact_observer_markov(fixation_m: float, pole: float, p: int = arxhk.DEFAULT_P) -> np.ndarray:
    """M_k = C (A - L C)^(k-1) [B L], k = 1..p, of the linearization's observer."""
    t, L = observer(fixation_m, pole)
    At = t.A - L @ t.C
    return np.array([np.hstack([t.C @ np.linalg.matrix_power(At, k) @ t.B,
                                t.C @ np.linalg.matrix_power(At, k) @ L]).ravel() for k in range(p)])


def markov_error(m: LinearModel, t: LinearModel, count: int = 20) -> float:
    """max_k |h_k - h^_k| / |h_k| over the first `count` plant Markov parameters."""
    err = 0.0
    for k in range(count):
        got = (m.C @ np.linalg.matrix_power(m.A, k) @ m.B).item()
        want = (t.C @ np.linalg.matrix_power(t.A, k) @ t.B).item()
        err = max(err, abs(got - want) / abs(want))
    return err


def nearest(values, target) -> complex:
    values = np.asarray(values, complex)
    return values[np.argmin(np.abs(values - target))]


def unstable_pole(t: LinearModel) -> float:
    return float(max(t.poles().real))


def test_appendix_b_hankel_is_the_zero_padded_block_toeplitz_of_the_appendix():
    p = 4
    M = np.arange(1, 2 * p + 1, dtype=float).reshape(p, 2)  # M_k = [2k - 1, 2k]
    H = arxhk.appendix_b_hankel(M)
    assert H.shape == (p, 2 * p)
    for i in range(p):
        for j in range(p):
            block = H[i, 2 * j:2 * j + 2]
            want = M[p - 1 + i - j] if j >= i else np.zeros(2)  # block (i, j) = M_{p+i-j}
            np.testing.assert_array_equal(block, want)
    np.testing.assert_array_equal(H[0], M[::-1].ravel())  # first row: M_p ... M_1


@pytest.mark.parametrize("fixation", [1.0, 0.7])
def test_appendix_b_is_exact_on_a_deadbeat_observer(fixation):
    """With A - L C nilpotent the zero padding is exact (C Atilde^k = 0 for k >= 4): Ho-Kalman
    on the observer recovers the plant. Measured: Markov parameters within 6e-6 (l0 1.0) and
    1.5e-4 (0.7), zeros within 5e-6 and 8e-7 relative; the poles within 4.5e-3 only, because
    the double integrator at 1 is a Jordan block (an error e in A splits it by ~sqrt(e))."""
    t = truth(fixation)
    A, B, C, L, At, S = arxhk.ho_kalman_observer(exact_observer_markov(fixation, 0.0))
    m = LinearModel(A, B, C)
    assert markov_error(m, t) < 1e-3
    for q in t.zeros():
        assert abs(nearest(m.zeros(), q) - q) < 1e-4 * abs(q)
    for pole in t.poles():
        assert abs(nearest(m.poles(), pole) - pole) < 1e-2
    assert S[4] < 1e-6 * S[0]  # rank 4: nothing left beyond the plant's order


def test_appendix_b_truncation_fails_when_the_observer_is_not_deadbeat():
    """The appendix assumes C Atilde^p [B L] ~ 0. For this plant the fourth Hankel singular
    value is small (0.037 of 10.6 with a deadbeat observer), and an observer with poles at
    0.3 needs gains of ~3,000 per metre, so the neglected blocks (0.3^10 x 3,000 ~ 0.02) are of
    its size: measured, the fifth singular value is 0.29 of the fourth and the unstable pole
    is lost by 0.2, from exact Markov parameters."""
    t = truth(1.0)
    A, B, C, L, At, S = arxhk.ho_kalman_observer(exact_observer_markov(1.0, 0.3))
    assert S[4] > 0.1 * S[3]
    m = LinearModel(A, B, C)
    assert max(abs(nearest(m.poles(), p) - p) for p in t.poles()) > 0.1


def test_both_variants_agree_where_both_are_exact():
    """Noise-free data: an ARX of order n = 4 is unique and is the deadbeat observer, so its
    coefficients zero-padded to p = 10 are exact observer Markov parameters. Appendix B on
    them and OKID on the p = 10 fit give the same plant (measured: both within 1e-4 of the
    linearization's Markov parameters)."""
    t = truth(1.0)
    data = linear_episodes(200, seed=4)
    g_z, g_u = arxhk.fit_arx(data, p=4)
    pad = np.zeros(arxhk.DEFAULT_P - 4)
    A, B, C, *_ = arxhk.ho_kalman_observer(arxhk.observer_markov(np.r_[g_z, pad], np.r_[g_u, pad]))
    via_b = LinearModel(A, B, C)
    via_okid = arxhk.fit(data, variant="okid")
    assert markov_error(via_b, t) < 1e-3
    assert markov_error(via_okid, t) < 1e-3
    assert markov_error(via_b, via_okid) < 1e-3


@pytest.mark.parametrize("scale", [True, False])
def test_appendix_b_as_written_on_noise_free_data_is_not_exact(scale):
    """p = 10 on noise-free data: the least-squares ARX is not unique, the minimum-norm one is
    not the deadbeat observer, and its Hankel matrix has rank above 4. Measured (both scalings):
    poles 0.16 away (1.339 and 1.100 for 1.068 and 1.0); OKID on the same fit is exact
    (test_sysid.test_io_methods_are_exact_on_noise_free_linear_data)."""
    t = truth(1.0)
    m = arxhk.fit(linear_episodes(600, seed=1), variant="appendix_b", scale=scale)
    assert m.provenance["variant"] == "appendix_b" and m.provenance["scale"] is scale
    assert max(abs(nearest(m.poles(), p) - p) for p in t.poles()) > 0.1
    S = m.provenance["hankel_singular_values"]
    assert S[4] > 0.01 * S[3]


@pytest.mark.parametrize("noise_m", [3e-4, 4e-3])
def test_both_variants_are_biased_by_output_noise(noise_m):
    """White measurement noise of 0.3 mm (the depth CNN's) and 4 mm (the RGB CNN's) on z: ARX
    least squares has noise in its regressors and is inconsistent. Measured on seeds 1-3 at
    l0 = 1.0, the unstable pole 1.068 comes out at 1.048-1.059 (okid) and 1.024-1.028
    (appendix_b) at 0.3 mm; 1.040-1.045 and 1.095-1.113 at 4 mm. Tolerance: 0.06."""
    t = truth(1.0)
    data = linear_episodes(600, seed=1, noise_m=noise_m)
    for variant in ("okid", "appendix_b"):
        got = nearest(arxhk.fit(data, variant=variant).poles(), unstable_pole(t))
        assert 0.005 < abs(got - unstable_pole(t)) < 0.06, (variant, got)


def test_okid_keeps_the_rhp_zero_with_depth_noise_and_appendix_b_loses_it():
    """l0 = 0.7, 0.3 mm of output noise, seeds 1-3 (measured): okid's unstable pole 1.047-1.048
    and RHP zero 1.104-1.105 (true 1.068 and 1.121); appendix_b has no pole above 1 near
    1.068 (0.930-0.937 nearest) and no zero near 1.121."""
    t = truth(0.7)
    zero = max(t.zeros(), key=lambda q: q.real)
    data = linear_episodes(600, seed=1, noise_m=3e-4, fixation_m=0.7)
    ok = arxhk.fit(data, variant="okid")
    assert abs(nearest(ok.poles(), unstable_pole(t)) - unstable_pole(t)) < 0.03
    assert abs(nearest(ok.zeros(), zero) - zero) < 0.03
    b = arxhk.fit(data, variant="appendix_b")
    assert abs(nearest(b.poles(), unstable_pole(t)) - unstable_pole(t)) > 0.1
    assert abs(nearest(b.zeros(), zero) - zero) > 0.3


def test_fit_rejects_unknown_variants_and_negative_ridge():
    data = linear_episodes(20, seed=0)
    with pytest.raises(ValueError, match="variant"):
        arxhk.fit(data, variant="paper")
    with pytest.raises(ValueError, match="ridge"):
        arxhk.fit(data, ridge=-1.0)


def test_ridge_shrinks_the_arx_coefficients():
    data = linear_episodes(100, seed=2)
    plain = np.r_[arxhk.fit_arx(data)]
    shrunk = np.r_[arxhk.fit_arx(data, ridge=10.0)]
    assert np.linalg.norm(shrunk) < np.linalg.norm(plain)


def test_identify_takes_the_variant_by_name():
    from cartpole_control.synthesis.design import identify

    data = linear_episodes(100, seed=5)
    m = identify(data, "arxhk", 1.0, None, 0, arxhk_variant="appendix_b")
    assert m.provenance["variant"] == "appendix_b"
    assert identify(data, "arxhk", 1.0, None, 0).provenance["variant"] == "okid"
    with pytest.raises(ValueError, match="variant"):
        identify(data, "arxhk", 1.0, None, 0, arxhk_variant="literal")


@pytest.mark.parametrize("fixation_m", [1.0, 0.7])
def test_integrators_variant_recovers_the_poles_and_keeps_the_double_integrator_under_noise(fixation_m):
    """"integrators" (the double integrator a known factor of the ARX polynomial): noise-free,
    every pole of the linearization within 1e-3 (measured: 1e-5, seeds 1-3); with 4 mm of
    noise two poles still at q = 1 to 1e-6, by construction, while the pendulum's stable pole
    is lost (a pair 0.41-0.45 +- 0.28-0.63j, seeds 1-3 at both fixations, measured) -- the
    ARX noise bias of the other variants."""
    t = truth(fixation_m)
    m = arxhk.fit(linear_episodes(600, seed=1, fixation_m=fixation_m), variant="integrators")
    assert m.provenance["variant"] == "integrators" and m.A.shape == (4, 4)
    assert max(abs(nearest(m.poles(), p) - p) for p in t.poles()) < 1e-3
    noisy = arxhk.fit(linear_episodes(600, seed=1, noise_m=4e-3, fixation_m=fixation_m), variant="integrators")
    assert sorted(abs(noisy.poles() - 1.0))[1] < 1e-6


def test_input_lag_holds_the_first_markov_parameter_at_zero():
    """input_lag = 2 leaves u_{t-1} out of the ARX: g_u[0] = 0, so the first plant Markov
    parameter is 0; okid's rank-4 Ho-Kalman keeps it small, not 0 (C B = 0.1 C A B, measured)."""
    data = linear_episodes(200, seed=2, noise_m=3e-4)
    g_z, g_u = arxhk.fit_arx(data, p=6, input_lag=2)
    assert g_u[0] == 0.0 and len(g_u) == len(g_z) == 6 and np.all(g_u[1:] != 0)
    assert arxhk.plant_markov(g_z, g_u, 3)[0] == 0.0
    m = arxhk.fit(data, variant="okid", input_lag=2)
    assert m.provenance["input_lag"] == 2
    assert abs((m.C @ m.B).item()) < 0.2 * abs((m.C @ m.A @ m.B).item())
    with pytest.raises(ValueError, match="input_lag"):
        arxhk.fit_arx(data, p=6, input_lag=7)
