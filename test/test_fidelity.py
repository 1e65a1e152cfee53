"""The PyBullet world realises the analytic model's ZOH map, and the check catches drift."""
import pybullet as p
import pytest

from cartpole_sim.plant import physics
from cartpole_sim.plant.fidelity import fidelity_report
from cartpole_sim.plant.model import POLE_MODELS, CartpoleParams
from cartpole_sim.plant.physics import CartpoleWorld

# The issue asks for 1% on the rate. The sim reaches 0.006%, and Bullet's default link
# damping (0.04) shifts the rate by 0.6%: a 0.1% bound on the rate is what catches it.
RATE_TOL = 1e-3
ENTRY_TOL = 1e-2  # every entry of [A B] within 1% of its column's scale


def passes(report) -> bool:
    return report["rate_rel_error"] < RATE_TOL and report["entry_rel_error_max"] < ENTRY_TOL


@pytest.mark.parametrize("pole_model", POLE_MODELS)
def test_sim_matches_zoh_linearization(pole_model):
    world = CartpoleWorld(CartpoleParams(pole_model=pole_model))
    r = fidelity_report(world)
    assert r["rate_rel_error"] < RATE_TOL, r
    assert r["entry_rel_error_max"] < ENTRY_TOL, r
    expected = {"point_mass": 3.285, "uniform_rod": 3.974}[pole_model]
    assert r["rate_fit_1_s"] == pytest.approx(expected, abs=2e-3)


def test_check_fails_with_default_link_damping():
    world = CartpoleWorld()
    for link in (-1, 0, 1):
        p.changeDynamics(world.body, link, linearDamping=0.04, angularDamping=0.04,
                         physicsClientId=world.client)
    assert not passes(fidelity_report(world))


def test_check_fails_with_joint_damping():
    world = CartpoleWorld()
    for joint in (0, 1):
        p.changeDynamics(world.body, joint, jointDamping=0.01, physicsClientId=world.client)
    assert not passes(fidelity_report(world))


def test_check_fails_when_step_drifts():
    world = CartpoleWorld()
    p.setPhysicsEngineParameter(fixedTimeStep=0.021 / world.substeps, physicsClientId=world.client)
    assert not passes(fidelity_report(world))


def test_check_fails_when_urdf_is_the_other_pole():
    world = CartpoleWorld(CartpoleParams(pole_model="uniform_rod"))
    world.params = CartpoleParams(pole_model="point_mass")  # the model the report compares with
    assert not passes(fidelity_report(world))


def test_check_fails_without_urdf_inertia_flag(monkeypatch):
    # Without the flag Bullet gives the links a tiny default inertia (there are no collision
    # shapes to derive one from): harmless for the point mass, 17% off for the rod.
    monkeypatch.setattr(physics.p, "URDF_USE_INERTIA_FROM_FILE", 0)
    assert not passes(fidelity_report(CartpoleWorld(CartpoleParams(pole_model="uniform_rod"))))


def test_force_is_clamped_to_actuator_limit():
    a, b = CartpoleWorld(), CartpoleWorld()
    a.reset([0, 0, 0, 0]), b.reset([0, 0, 0, 0])
    assert a.step(1000.0) == pytest.approx(b.step(10.0))
