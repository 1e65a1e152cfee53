import math

import numpy as np
import pytest

from cartpole_sim.plant.model import (CartpoleParams, check_fixation, continuous_linearization,
                                euler_discretization, output_matrix, unstable_rate_1_s,
                                zoh_discretization)


def test_point_mass_rate_matches_paper_closed_form():
    p = CartpoleParams()
    expected = math.sqrt((p.cart_mass_kg + p.pole_mass_kg) * p.gravity_m_s2 / (p.cart_mass_kg * p.pole_length_m))
    assert unstable_rate_1_s(p) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(3.285, abs=1e-3)


def test_euler_poles_match_paper_sec2():
    # Paper Sec. 2: poles at 1 (twice) and 1 +- tau sqrt((M+m) g / (M l)).
    p = CartpoleParams()
    A, _ = euler_discretization(p)
    w = p.control_period_s * unstable_rate_1_s(p)
    assert np.sort(np.linalg.eigvals(A).real) == pytest.approx(np.sort([1 - w, 1, 1, 1 + w]), abs=1e-9)


@pytest.mark.parametrize("l0", [0.9, 0.7, 0.5])
def test_continuous_zeros_of_force_to_z(l0):
    # Zeros of u -> z for the point mass are at +- sqrt(g / (l - l0)) (paper Sec. 2).
    import control

    p = CartpoleParams()
    A, B = continuous_linearization(p)
    sys = control.ss(A, B, output_matrix(l0), 0)
    zeros = np.sort(np.real(control.zeros(sys)))
    w = math.sqrt(p.gravity_m_s2 / (p.pole_length_m - l0))
    assert zeros == pytest.approx([-w, w], rel=1e-6)


def test_uniform_rod_linearization():
    p = CartpoleParams(pole_model="uniform_rod")
    M, m, g, l = 1.0, 0.1, 9.81, 1.0
    # Rod: (M+m) h'' + m l/2 th'' = u ; (m l^2/3) th'' + m l/2 h'' = m g l/2 th
    rate = math.sqrt(m * g * l / 2 * (M + m) / ((M + m) * m * l**2 / 3 - (m * l / 2) ** 2))
    assert unstable_rate_1_s(p) == pytest.approx(rate, rel=1e-12)


def test_zoh_approaches_euler_for_small_steps():
    A_z, B_z = zoh_discretization(CartpoleParams(), period_s=1e-5)
    A_e, B_e = euler_discretization(CartpoleParams(), period_s=1e-5)
    assert np.abs(A_z - A_e).max() < 1e-8 and np.abs(B_z - B_e).max() < 1e-8


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.01, float("nan")])
def test_fixation_outside_range_is_refused(bad):
    with pytest.raises(ValueError, match="fixation"):
        check_fixation(bad)


def test_bad_params_are_refused():
    with pytest.raises(ValueError, match="pole_model"):
        CartpoleParams(pole_model="rope")
    with pytest.raises(ValueError, match="cart_mass_kg"):
        CartpoleParams(cart_mass_kg=0)
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="force_duty"):
            CartpoleParams(force_duty=bad)


@pytest.mark.parametrize("pole_model", ["point_mass", "uniform_rod"])
def test_the_paper_codes_actuator_gives_a_fifth_of_the_impulse_as_the_zoh_says(pole_model):
    """force_duty = 0.2 (the force on the first 4 of 20 sub-steps, as the paper's code's
    TORQUE_CONTROL acted on 1 of its 5): from rest, one 10 N period leaves the cart a fifth of
    the held force's velocity, and each plant's velocities are what zoh_discretization says."""
    from cartpole_sim.plant.physics import CartpoleWorld

    velocity = {}
    for duty in (1.0, 0.2):
        params = CartpoleParams(pole_model=pole_model, force_duty=duty)
        world = CartpoleWorld(params)
        world.reset([0.0, 0.0, 0.0, 0.0])
        x = world.step(10.0)
        world.close()
        _, Bd = zoh_discretization(params)
        assert x[[1, 3]] == pytest.approx(10.0 * Bd[[1, 3], 0], rel=1e-3)
        velocity[duty] = x[1]
    assert velocity[0.2] / velocity[1.0] == pytest.approx(0.2, rel=1e-3)
