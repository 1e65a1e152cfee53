"""Theorem 1 bounds, checked against closed forms and an independent zero computation."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import ss2tf

from cartpole_control.synthesis.limits import poles_and_zeros, theorem1_bound
from cartpole_sim.plant.model import CartpoleParams, output_matrix, zoh_discretization

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
P = CartpoleParams()
TAU = P.control_period_s


@pytest.mark.parametrize("l0,expected", [(1.0, 1.00), (0.9, 2.09), (0.8, 2.89), (0.7, 3.85)])
def test_euler_bound_is_the_papers_closed_form(l0, expected):
    # Paper Sec. 2: unstable pole 1 + tau sqrt((M+m) g / (M l)), zero 1 + tau sqrt(g / (l - l0)).
    p = 1 + TAU * math.sqrt((P.cart_mass_kg + P.pole_mass_kg) * P.gravity_m_s2 / (P.cart_mass_kg * P.pole_length_m))
    bound = theorem1_bound(*poles_and_zeros(l0, P, "euler"))
    if l0 < 1.0:
        q = 1 + TAU * math.sqrt(P.gravity_m_s2 / (P.pole_length_m - l0))
        assert bound == pytest.approx(abs(p * q - 1) / abs(p - q), rel=1e-9)
    assert bound == pytest.approx(expected, abs=0.01)


@pytest.mark.parametrize("l0,expected", [(1.0, 1.06), (0.9, 2.00), (0.8, 2.77), (0.7, 3.71)])
def test_zoh_bound_with_independently_computed_zeros(l0, expected):
    A, B = zoh_discretization(P)
    num, den = ss2tf(A, B, output_matrix(l0), np.zeros((1, 1)))
    zeros = np.roots(np.trim_zeros(num[0], "f"))
    poles = np.roots(den)
    assert theorem1_bound(poles, zeros) == pytest.approx(expected, abs=0.01)
    assert theorem1_bound(*poles_and_zeros(l0, P, "zoh")) == pytest.approx(theorem1_bound(poles, zeros), rel=1e-6)


def test_zoh_sampling_zero_near_minus_ten_at_full_fixation():
    _, zeros = poles_and_zeros(1.0, P, "zoh")
    assert np.min(np.abs(zeros - (-9.9))) < 0.05


def test_bound_grows_as_fixation_drops():
    bounds = [theorem1_bound(*poles_and_zeros(l0, P, "zoh")) for l0 in (1.0, 0.9, 0.8, 0.7, 0.5, 0.3)]
    assert all(b2 > b1 for b1, b2 in zip(bounds, bounds[1:]))


def test_uniform_rod_has_no_unstable_zero_above_two_thirds():
    # The rod's continuous zeros stay on the imaginary axis for l0 > 2l/3: ZOH keeps them on the circle.
    rod = CartpoleParams(pole_model="uniform_rod")
    for l0 in (1.0, 0.9, 0.8, 0.7):
        assert theorem1_bound(*poles_and_zeros(l0, rod, "zoh")) == pytest.approx(1.0)
    assert theorem1_bound(*poles_and_zeros(0.6, rod, "zoh")) > 1.5


def test_no_unstable_zero_means_bound_one():
    assert theorem1_bound([1.07, 0.93, 1.0, 1.0], [0.5, -0.2]) == 1.0


def test_limits_script_json():
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "limits.py"), "--fixations", "1.0", "0.7", "--json"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout.strip().splitlines()[-1])
    assert {(r["fixation"], r["discretization"]) for r in rows} == {(1.0, "euler"), (1.0, "zoh"), (0.7, "euler"), (0.7, "zoh")}
    for r in rows:
        assert set(r) == {"fixation", "pole_model", "discretization", "poles", "zeros", "bound"}
    bad = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "limits.py"), "--fixations", "1.5"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
