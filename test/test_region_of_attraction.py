"""The region of attraction on a grid of initial states (issue 35, item 2)."""
import numpy as np
import pytest

from cartpole_sim.plant.simulation import Simulation
from cartpole_control.evaluation.region_of_attraction import region_of_attraction, summarize
from cartpole_control.synthesis.hinf import HinfController, controller_path
from cartpole_perception.estimator import FixationEstimator


def test_summary_counts_the_slice_without_assuming_monotone_success():
    positions, angles = [-0.2, 0.0, 0.2], [-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0]
    steps = np.full((3, 7), 500)
    steps[1, 1] = 10  # at h0 = 0, -4 deg fails while -6 deg succeeds: the slice stops at 2 deg
    steps[0, :] = 10  # h0 = -0.2 fails everywhere
    s = summarize(steps, positions, angles, 500)
    assert s["max_angle_deg"] == 2.0
    assert (s["successes"], s["trials"]) == (13, 21) and s["area"] == pytest.approx(13 / 21)
    assert s["area_m_deg"] == pytest.approx(13 * 0.2 * 2.0)
    assert summarize(np.full((3, 7), 10), positions, angles, 500)["max_angle_deg"] == 0.0


def test_a_shipped_controller_has_a_region_around_upright():
    sim = Simulation(fixation_m=1.0, seed=0)
    ctrl = HinfController.from_file(controller_path("true", 1.0))
    roa = region_of_attraction(sim, ctrl, FixationEstimator("true", 1.0), positions_m=(-0.1, 0.0, 0.1),
                               angles_deg=(-2.0, 0.0, 2.0, 14.9))
    assert np.asarray(roa["steps"]).shape == (3, 4)
    assert roa["steps"][1][1] == 500 and roa["max_angle_deg"] >= 2.0
    assert min(row[3] for row in roa["steps"]) < 500  # 14.9 deg from rest is past what it holds
