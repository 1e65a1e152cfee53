"""The perception error analysis (error_analysis.py): statistics, the pose map, white or not."""
import numpy as np
import pytest

from cartpole_perception.error_analysis import (autocorrelation, error_map, error_stats, power_spectrum,
                                                white_noise_fraction)


def test_error_stats_in_millimetres():
    z = np.zeros(4)
    s = error_stats(np.array([0.001, -0.001, 0.002, 0.002]), z)
    assert s["bias_mm"] == pytest.approx(1.0) and s["max_abs_mm"] == pytest.approx(2.0)
    assert s["rmse_mm"] == pytest.approx(np.sqrt((1 + 1 + 4 + 4) / 4))


def test_error_map_bins_mean_and_rms():
    h = np.array([-0.5, -0.5, 0.5])
    th = np.array([0.1, 0.1, -0.1])
    e = np.array([1.0, 3.0, -2.0])
    mean, rms = error_map(h, th, e, np.array([-1.0, 0.0, 1.0]), np.array([-1.0, 0.0, 1.0]))
    assert mean[0, 1] == pytest.approx(2.0) and rms[0, 1] == pytest.approx(np.sqrt(5.0))
    assert mean[1, 0] == pytest.approx(-2.0)
    assert np.isnan(mean[0, 0]) and np.isnan(mean[1, 1])


def test_white_error_is_told_from_slowly_varying_error():
    rng = np.random.default_rng(0)
    white = [rng.normal(size=500) for _ in range(4)]
    rho = autocorrelation(white, 50)
    assert rho[0] == pytest.approx(1.0) and abs(rho[1]) < 0.1
    assert white_noise_fraction(rho, 2000) > 0.85
    slow = []  # AR(1), phi = 0.95: what an error that follows the state looks like
    for s in white:
        x = np.zeros_like(s)
        for k in range(1, len(s)):
            x[k] = 0.95 * x[k - 1] + s[k]
        slow.append(x)
    rho = autocorrelation(slow, 50)
    assert rho[1] == pytest.approx(0.95, abs=0.05) and white_noise_fraction(rho, 2000) < 0.3
    f, p = power_spectrum(slow, dt_s=0.02, nfft=128)
    assert f[-1] == pytest.approx(25.0) and p[1] > 10 * p[-1]  # red: power at low frequencies


def test_perception_report_measures_a_shipped_model(tmp_path):
    """scripts/perception_report.py on one shipped model, few poses and one closed-loop episode:
    the JSON row has the error statistics, the closed-loop character and the timing, and both
    figures are written."""
    import json
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    p = subprocess.run([sys.executable, os.path.join(root, "scripts", "perception_report.py"), "--fixations", "1.0",
                        "--modalities", "depth", "--images", "40", "--episodes", "1", "--threads", "1",
                        "--out", str(tmp_path), "--json"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    (row,) = json.loads(p.stdout.strip().splitlines()[-1])
    for key in ("nrmse_percent", "rmse_mm", "bias_mm", "max_abs_mm", "p99_abs_mm", "infer_ms", "closed_loop"):
        assert key in row, key
    assert row["rmse_mm"] <= row["max_abs_mm"] and row["closed_loop"]["steps"] >= 1
    assert -1.0 <= row["closed_loop"]["rho_lag1"] <= 1.0
    assert (tmp_path / "error_maps.png").stat().st_size > 0
    assert (tmp_path / "error_closed_loop.png").stat().st_size > 0
    assert (tmp_path / "table.md").read_text().count("| 1.0 | depth |") == 1
