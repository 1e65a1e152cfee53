"""The one-change ARXHK study's plain functions (cartpole_control/studies/arxhk_study.py) and its
script, on the sim's own linearization: no bags, no ROS."""
import os

import numpy as np
import pytest

from cartpole_control.sysid import arxhk
from cartpole_control.sysid.linear_model import LinearModel
from test_arxhk_variants import markov_error
from test_sysid import linear_episodes, truth


def test_study_truncation_keeps_each_trajectory_up_to_the_angle():
    from cartpole_control.studies.arxhk_study import truncate

    data = linear_episodes(30, seed=6)
    cut = truncate(data, 5.0)
    assert len(cut) == len(data)
    for t, c in zip(data, cut):
        theta = np.abs(c.state[:, 2])
        assert np.all(theta[:-1] <= np.deg2rad(5.0))  # only the last frame may be over
        np.testing.assert_array_equal(c.z, t.z[:len(c.z)])
        assert np.isnan(c.u[-1])


def test_study_physical_coordinates_keep_the_model_and_match_the_true_state():
    """A similarity: the same poles, zeros and Markov parameters; on an exact model the
    matrices are the linearization's own."""
    from cartpole_control.studies.arxhk_study import physical_coordinates
    from cartpole_control.synthesis.limits import discrete_plant

    t = truth(0.8)
    m = arxhk.fit(linear_episodes(300, seed=1, fixation_m=0.8))
    p = physical_coordinates(m, discrete_plant(0.8))
    assert markov_error(p, m) < 1e-8
    np.testing.assert_allclose(p.A, t.A, atol=1e-4)
    np.testing.assert_allclose(p.C, t.C, atol=1e-6)
    with pytest.raises(ValueError, match="order"):
        physical_coordinates(arxhk.fit(linear_episodes(300, seed=1), n=5), discrete_plant(1.0))


def test_study_robustness_is_zero_for_the_true_model_and_grows_with_model_error():
    from cartpole_control.studies.arxhk_study import robustness
    from cartpole_control.synthesis.design import design
    from cartpole_control.synthesis.limits import discrete_plant

    G = discrete_plant(0.8)
    t = truth(0.8)
    d, rec = design(t, 0.01, 0.8)
    exact = robustness(t, d.K, G)
    assert exact["delta"] < 1e-9 and exact["delta_T"] < 1e-9
    off = LinearModel(t.A, 1.2 * t.B, t.C)  # a 20% gain error: Delta = 0.2 at every frequency
    r = robustness(off, d.K, G)
    assert abs(r["delta"] - 0.2) < 1e-9 and r["unstable_poles_model"] == r["unstable_poles_true"] == 1


def test_study_script_answers_help_at_once_and_names_the_sensors_of_the_package():
    import subprocess
    import sys
    import time

    from cartpole_sim.cells import SENSORS

    script = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts", "arxhk_study.py")
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, script, "--help"], capture_output=True, text=True, timeout=30)
    assert p.returncode == 0 and "--cells" in p.stdout and time.monotonic() - t0 < 2.0
    bad = subprocess.run([sys.executable, script, "--cells", "sonar:1.0"], capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and "sensor in" in bad.stderr
    assert f"sensor in {SENSORS}" in bad.stderr


def test_candidates_table_counts_stable_datasets_and_cells_at_the_target():
    from cartpole_control.studies.arxhk_candidates import candidates_table
    from cartpole_control.studies.arxhk_study import Change

    cands = (Change("a"), Change("b", {"p": 20}))
    rows = []
    for cell, stable_a, stable_b in ((("true", 1.0), 7, 4), (("depth", 1.0), 5, 7)):
        for k in range(7):
            for label, n_ok in (("a", stable_a), ("b", stable_b)):
                rows.append({"sensor": cell[0], "fixation": cell[1], "candidate": label, "dataset": k,
                             "stable": k < n_ok, "rho_true": 0.99 if k < n_ok else 1.01})
    lines = candidates_table(rows, cands).splitlines()
    assert lines[0] == "| candidate | true 1.0 | depth 1.0 | cells at target |"
    assert lines[2].startswith("| a | 7/7 (0.990) | 5/7 (0.990) | 2/2 |")
    assert lines[3].startswith("| b | 4/7 (0.990) | 7/7 (0.990) | 1/2 |")  # median of 4 x 0.99, 3 x 1.01


def test_candidates_document_carries_the_reading_kept_beside_it(tmp_path):
    from cartpole_control.studies.arxhk_candidates import READING_FILE, CandidatesPlan, candidates_document
    from cartpole_control.studies.arxhk_study import Change

    rows = [{"sensor": "true", "fixation": 1.0, "candidate": "a", "dataset": 0, "stable": True, "rho_true": 0.9}]
    plan = CandidatesPlan(datasets=1, candidates=(Change("a"),), out=str(tmp_path), command="cmd")
    assert "## Reading" not in candidates_document(rows, plan)
    (tmp_path / READING_FILE).write_text("What the table says.\n")
    doc = candidates_document(rows, plan)
    assert "`cmd`" in doc and "| a | 1/1 (0.900) |" in doc
    assert doc.endswith("## Reading\n\nWhat the table says.\n")


def test_candidates_script_answers_help_at_once_and_refuses_zero_datasets():
    import subprocess
    import sys
    import time

    script = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts",
                          "arxhk_candidates.py")
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, script, "--help"], capture_output=True, text=True, timeout=30)
    assert p.returncode == 0 and "--datasets" in p.stdout and time.monotonic() - t0 < 2.0
    bad = subprocess.run([sys.executable, script, "--datasets", "0"], capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and "at least 1" in bad.stderr
