"""reduction.py: balanced truncation that keeps a discrete model's unstable modes."""
import control
import numpy as np
import pytest

from cartpole_control.sysid.reduction import reduce_keeping_unstable, split_unstable


def model():
    """Double integrator, an unstable pole 1.07, a dominant stable pole 0.9 and a weak, fast
    one 0.2 with a tiny residue: 6 states in a random basis."""
    poles = [1.0, 1.0, 1.07, 0.9, 0.2, -0.3]
    sys = control.tf(np.poly([0.5, -0.8]) * 1e-3, np.poly(poles), 0.02) \
        + control.tf([1e-7], np.poly([0.2]), 0.02)
    s = control.ss(sys)
    T = np.random.default_rng(0).standard_normal((s.nstates, s.nstates))
    return np.linalg.solve(T, s.A @ T), np.linalg.solve(T, s.B), s.C @ T


def response(A, B, C, w):
    return np.array([(C @ np.linalg.solve(np.exp(1j * x) * np.eye(len(A)) - A, B)).item() for x in w])


def test_split_unstable_is_an_exact_additive_decomposition():
    A, B, C = model()
    (A1, B1, C1), (A2, B2, C2) = split_unstable(A, B, C)
    assert A1.shape == (3, 3) and np.all(abs(np.linalg.eigvals(A2)) < 1 - 1e-6)
    w = np.linspace(0.01, 3.0, 50)
    full, parts = response(A, B, C, w), response(A1, B1, C1, w) + response(A2, B2, C2, w)
    assert np.max(abs(parts - full) / abs(full)) < 1e-8


def test_reduction_keeps_the_unstable_modes_and_drops_the_weak_stable_ones():
    A, B, C = model()
    Ar, Br, Cr, hsv = reduce_keeping_unstable(A, B, C, 5)
    poles = np.linalg.eigvals(Ar)
    assert Ar.shape == (5, 5)
    assert sorted(abs(poles - 1.0))[1] < 1e-5 and min(abs(poles - 1.07)) < 1e-9  # 2e-6 measured: the basis
    assert len(hsv) == 3 and hsv[0] > hsv[-1]
    w = np.linspace(0.01, 3.0, 50)
    full, red = response(A, B, C, w), response(Ar, Br, Cr, w)
    # balanced truncation's bound: ||G - Gr||inf <= 2 (sum of the discarded Hankel singular values)
    assert 0 < np.max(abs(red - full)) <= 2 * hsv[2:].sum() * (1 + 1e-6)
    with pytest.raises(ValueError, match="more than the order"):
        reduce_keeping_unstable(A, B, C, 2)
