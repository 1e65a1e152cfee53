"""H-infinity synthesis (bounded time, Theorem 1 respected), the run-time controller, the node."""
import multiprocessing as mp
import time

import control
import numpy as np
import pytest

from cartpole_control.synthesis import hinf_synthesis as hs
from cartpole_control.synthesis.hinf import HinfController, controller_path, save_controller
from cartpole_control.synthesis.limits import discrete_plant, poles_and_zeros, theorem1_bound
from cartpole_control.sysid.linear_model import LinearModel
from cartpole_sim.plant.model import CartpoleParams, output_matrix, zoh_discretization


def true_model(l0: float) -> LinearModel:
    A, B = zoh_discretization(CartpoleParams())
    return LinearModel(A, B, output_matrix(l0))


def _synth(q, l0, eps):
    d = hs.synthesize(true_model(l0), eps)
    q.put((d.gamma, d.synthesis_s))


def test_synthesis_returns_in_bounded_time():
    """In a child process with a hard 60 s limit (hinfsyn on the discrete plant ran > 10 min)."""
    q = mp.get_context("spawn").Queue()
    p = mp.get_context("spawn").Process(target=_synth, args=(q, 0.7, 5e-3))
    t0 = time.monotonic()
    p.start()
    p.join(60)
    if p.is_alive():
        p.kill()
        pytest.fail("H-infinity synthesis did not return within 60 s")
    gamma, took = q.get(timeout=5)
    assert np.isfinite(gamma) and took < 10, (gamma, took)
    assert time.monotonic() - t0 < 60


@pytest.mark.parametrize("l0", [1.0, 0.8, 0.7])
def test_design_is_stable_and_respects_theorem_1(l0):
    """Designed on the true ZOH model: internally stable, and ||T||_inf is at least the
    Theorem 1 bound, as it must be for every stabilizing controller."""
    m = true_model(l0)
    d = hs.synthesize(m, 5e-3)
    checks = hs.check(d, m, discrete_plant(l0))
    assert checks["stable_with_model"] and checks["stable_with_true"]
    bound = theorem1_bound(*poles_and_zeros(l0))
    assert checks["hinf_T_true"] >= bound * (1 - 1e-3), (checks["hinf_T_true"], bound)


def test_gamma_is_near_optimal():
    """No admissible controller 2% below the returned gamma; the returned one achieves it."""
    m = true_model(0.8)
    d = hs.synthesize(m, 5e-3)
    P = hs.generalized_plant(m, 5e-3)
    cl = hs.lft_lower(P, d.K)
    assert hs.is_stable(cl) and hs.hinf_norm(cl) <= d.gamma * (1 + 1e-6)
    below = hs._sb10dd(P, 0.98 * d.gamma)  # None: SB10DD finds no controller at that level
    assert below is None or not hs.is_stable(hs.lft_lower(P, below)) \
        or hs.hinf_norm(hs.lft_lower(P, below)) > 0.98 * d.gamma
    above = hs._sb10dd(P, 1.02 * d.gamma)  # and 2% above the bisection's gamma one exists
    assert above is not None and hs.is_stable(hs.lft_lower(P, above))
    assert hs.hinf_norm(hs.lft_lower(P, above)) <= 1.02 * d.gamma * (1 + 1e-6)


def test_hinf_norm_matches_a_closed_form():
    """|1 / (z - a)| peaks at z = 1 (a > 0): 1 / (1 - a)."""
    sys = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.02)
    assert hs.hinf_norm(sys) == pytest.approx(2.0, rel=1e-6)


def test_controller_runs_the_state_space_recursion_resets_and_saturates(tmp_path):
    d = hs.synthesize(true_model(0.9), 5e-3)
    path = tmp_path / "k.json"
    save_controller(str(path), d.K, {"gamma": d.gamma})
    c = HinfController.from_file(str(path), force_limit_n=1e9)
    y = 1e-4 * np.sin(np.arange(50) / 3.0)
    ours = np.array([c.act(v) for v in y])
    ref = control.forced_response(d.K, T=np.arange(50) * 0.02, U=y).outputs.reshape(-1)
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
    c.reset()
    assert c.act(y[0]) == pytest.approx(ref[0])  # state zeroed: the same first answer
    sat = HinfController.from_file(str(path), force_limit_n=10.0)
    assert abs(sat.act(1.0)) == 10.0  # a 1 m reading is far outside the linear range


def test_best_method_picks_the_cells_highest_recorded_score(tmp_path):
    d = hs.synthesize(true_model(0.9), 5e-3)
    for method, reward in (("fullstate", 120.0), ("arxhk", 0.0), ("n4sid", 300.0)):
        save_controller(str(tmp_path / f"hinf_{method}_depth_l0_0.90.json"), d.K,
                        {"score": {"mean_reward": reward}})
    assert controller_path("depth", 0.9, "best", str(tmp_path)).endswith("hinf_n4sid_depth_l0_0.90.json")
    (tmp_path / "hinf_n4sid_depth_l0_0.90.json").unlink()
    assert controller_path("depth", 0.9, "best", str(tmp_path)).endswith("hinf_fullstate_depth_l0_0.90.json")
    assert controller_path("rgb", 0.9, "best", str(tmp_path)).endswith("hinf_n4sid_rgb_l0_0.90.json")  # none
    with pytest.raises(ValueError):
        controller_path("depth", 0.9, "lqr", str(tmp_path))
