"""The plant comparison report: rod beside point mass beside the paper, from two sweeps' results."""
import json
import os
import subprocess
import sys

import pytest

from cartpole_sim.experiments.plant_comparison import bound, comparison_rows, write_report

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _cell(f, s, c, mean, pole_model=None, **extra):
    cell = {"fixation": f, "sensor": s, "controller": c, "mean_reward": mean, "stderr": 1.0,
            "success_rate": mean / 500, "episodes": 100, **extra}
    if pole_model:
        cell["pole_model"] = pole_model
    return cell


def _results(tmp_path):
    pm = [_cell(1.0, "true", "hinf", 500.0, hinf_T=3.0, hinf_method="n4sid"),
          _cell(0.7, "true", "hinf", 193.0, hinf_T=9.0, hinf_method="n4sid"),
          _cell(1.0, "rgb", "sac", 100.0)]  # no rod counterpart: left out of the comparison
    rod = [_cell(1.0, "true", "hinf", 384.0, "uniform_rod", hinf_T=7.5, hinf_method="n4sid"),
           _cell(0.7, "true", "hinf", 380.0, "uniform_rod", hinf_T=42.0, hinf_method="n4sid")]
    for name, cells in (("pm.json", pm), ("rod.json", rod)):
        (tmp_path / name).write_text(json.dumps(cells))
    return str(tmp_path / "pm.json"), str(tmp_path / "rod.json")


def test_the_rods_bound_is_one_and_the_point_mass_grows_as_l0_falls():
    assert bound(1.0, "uniform_rod") == pytest.approx(1.0)
    assert bound(0.7, "uniform_rod") == pytest.approx(1.0)
    assert bound(1.0, "point_mass") == pytest.approx(1.055, abs=1e-3)
    assert bound(0.7, "point_mass") == pytest.approx(3.705, abs=1e-3)
    assert bound(0.7, "uniform_rod", "euler") > 1.0  # Euler pushes the rod's zeros off the circle


def test_report_joins_the_two_plants_and_the_paper_per_cell(tmp_path):
    pm, rod = _results(tmp_path)
    rep = write_report(str(tmp_path / "out"), pm, rod,
                       perception=[{"sensor": "depth", "fixation": 1.0, "pole_model": "uniform_rod",
                                    "frames": 500, "rmse_mm": 0.28, "max_abs_mm": 0.7}])
    rows = rep["rows"]
    assert [(r["sensor"], r["controller"], r["fixation"]) for r in rows] == [("true", "hinf", 1.0),
                                                                            ("true", "hinf", 0.7)]
    first = rows[0]
    assert first["paper"]["mean_reward"] == pytest.approx(380.44)
    assert first["uniform_rod"]["mean_reward"] == 384.0 and first["point_mass"]["mean_reward"] == 500.0
    assert first["uniform_rod"]["hinf_T"] == 7.5 and first["point_mass"]["bound_zoh"] > 1.0
    held = {(t["pole_model"], t["trend"]): t["held"] for t in rep["trends"]}
    assert held[("point_mass", "worse with lower l0")] is True
    assert held[("uniform_rod", "worse with lower l0")] is True  # 380 vs 384: within the noise
    md = (tmp_path / "out" / "plants.md").read_text()
    assert "| true | hinf | 1.0 | 380.4 (0.76) | 384.0 ± 1.0 (0.77) | 500.0 ± 1.0 (1.00) | 1.000 / 1.055 | 7.50 / 3.00 |" in md
    assert "0.28" in md and (tmp_path / "out" / "plants.png").stat().st_size > 10_000
    # rewritten without perception figures, the earlier ones are kept
    write_report(str(tmp_path / "out"), pm, rod)
    assert json.loads((tmp_path / "out" / "plants.json").read_text())["perception"][0]["rmse_mm"] == 0.28


def test_comparison_rows_leave_a_plant_blank_where_its_sweep_has_no_cell():
    rows = comparison_rows([_cell(1.0, "true", "sac", 500.0, "point_mass")])
    assert "mean_reward" not in rows[0]["uniform_rod"] and rows[0]["uniform_rod"]["bound_zoh"] == pytest.approx(1.0)


def test_the_script_without_the_rod_sweep_exits_2_naming_it(tmp_path):
    pm, _ = _results(tmp_path)
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "plants_report.py"), "--point-mass", pm,
                        "--rod", str(tmp_path / "none" / "results.json"), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "scripts/sweep.py" in p.stderr, p.stderr
    assert not (tmp_path / "out").exists()
