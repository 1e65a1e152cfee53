"""The conjecture study (issue 35): samples per family, the target check, the cached rows."""
import json

import numpy as np

import pytest

from cartpole_control.studies import conjecture, conjecture_budgets, conjecture_report, sac_snapshots
from cartpole_control.synthesis.limits import discrete_plant
from cartpole_control.sysid.cell_data import CellData
from cartpole_control.sysid.linear_model import LinearModel


def row(controller, sensor="rgb", l0=1.0, reward=400.0, area=0.5, samples=20_000):
    return {"sensor": sensor, "l0": l0, "plant": "point_mass", "controller": controller, "file": "f",
            "samples": samples, "data": "d", "mean_reward": reward, "success_rate": 0.5, "stderr": 1.0,
            "episodes": 20, "seed": 12345, "roa_max_angle_deg": 4.0, "roa_area": area, "roa_area_m_deg": 1.0,
            "roa": {"positions_m": [0.0], "angles_deg": [-2.0, 0.0, 2.0]}}


def test_samples_are_the_identification_data_or_the_env_steps_and_say_which():
    assert conjecture.samples_spent("sac", {"env_steps": 30981, "command": "train_sac.py --transfer-from true"}) == {
        "samples": 30981, "data": "SAC env steps (of the true-z policy, transferred)"}
    hinf = conjecture.samples_spent("hinf", {"samples": 20000, "method": "fullstate", "sensor": "rgb"})
    assert hinf["samples"] == 20000 and "full state" in hinf["data"]
    mpc = conjecture.samples_spent("mpc", {"samples": 20000, "data_sensor": "rgb", "identification": "arxhk"})
    assert mpc["data"] == "identification, rgb z (arxhk)"


def test_the_target_needs_reward_region_and_a_quarter_of_the_samples():
    rows = [row("sac", reward=480.0, area=0.6, samples=100_000),
            row("mpc", reward=440.0, area=0.56, samples=20_000),  # within 10 %, a fifth of the samples
            row("hinf", reward=300.0, area=0.6, samples=20_000),  # misses on reward
            row("sac", l0=0.8, reward=400.0, area=0.4, samples=60_000),
            row("mpc", l0=0.8, reward=400.0, area=0.4, samples=20_000)]  # a third of the samples
    checks = {(c["l0"], c["controller"]): c for c in conjecture_report.target_check(rows)}
    assert checks[(1.0, "mpc")]["met"] and not checks[(1.0, "hinf")]["met"]
    assert not checks[(1.0, "hinf")]["reward_ok"] and checks[(1.0, "hinf")]["samples_ok"]
    assert not checks[(0.8, "mpc")]["met"] and not checks[(0.8, "mpc")]["samples_ok"]
    text = conjecture_report.conclusion(rows)
    assert text.startswith("The conjecture holds here on RGB: MPC at l0 = 1.0") and text.count(". ") == 1
    text = conjecture_report.conclusion(rows[1:])  # no SAC at l0 = 1.0: only l0 = 0.8 is checked
    assert text.startswith("No model-based controller meets the target") and "MPC at l0 = 0.8" in text
    assert text.split(". ")[0].endswith("misses on samples")


def test_the_report_files_carry_the_schema_of_the_issue(tmp_path):
    conjecture_report.write([row("sac", samples=100_000), row("mpc")], str(tmp_path), "python scripts/conjecture.py")
    d = json.loads((tmp_path / "conjecture.json").read_text())
    want = {"sensor", "l0", "controller", "samples", "mean_reward", "success_rate", "roa_max_angle_deg", "roa_area"}
    assert all(want <= set(c) for c in d["cells"]) and len(d["cells"]) == 2
    md = (tmp_path / "conjecture.md").read_text()
    assert "| point mass | rgb | 1.0 | MPC | 20,000 |" in md and "**met**" in md
    assert (tmp_path / "conjecture.png").stat().st_size > 1000


@pytest.mark.parametrize("controller", ["mpc", "hinf"])
def test_a_measured_row_is_kept_and_not_measured_again(tmp_path, monkeypatch, controller):
    store = str(tmp_path / "rows.jsonl")
    grid = dict(positions_m=(0.0,), angles_deg=(0.0, 13.0))
    first = conjecture.rows([("true", 1.0)], (controller,), episodes=2, store=store, **grid)
    r = first[0]
    assert r["controller"] == controller and r["samples"] > 0 and r["roa"]["steps"][0][0] == 500
    assert r["roa_area"] in (0.5, 1.0) and r["mean_reward"] > 0

    def fail(*args, **kwargs):
        raise AssertionError("measured again")

    monkeypatch.setattr(conjecture, "measure", fail)
    assert conjecture.rows([("true", 1.0)], (controller,), episodes=2, store=store, **grid) == first
    with pytest.raises(AssertionError, match="measured again"):  # another grid is another row
        conjecture.rows([("true", 1.0)], (controller,), episodes=2, store=store, positions_m=(0.0,),
                        angles_deg=(0.0,))


def test_the_ablation_is_the_cells_mpc_weights_on_the_true_z_model_and_is_not_run_on_true_z(tmp_path):
    ctrl = conjecture.mpc_on_true_model("rgb", 1.0)
    true, rgb = (conjecture.shipped_controller("mpc", s, 1.0) for s in ("true", "rgb"))
    assert (ctrl.model.A == true.model.A).all() and ctrl.weights == rgb.weights
    spent = conjecture.samples_spent("mpc_true_model", {"samples": 20000})
    assert spent["samples"] == 20000 and "ablation" in spent["data"]
    assert conjecture.rows([("true", 1.0)], ("mpc_true_model",), store=str(tmp_path / "r.jsonl")) == []


def test_the_samples_axis_identifies_again_from_the_budget_and_holds_the_cells_weights(tmp_path, monkeypatch):
    P = discrete_plant(1.0)
    truth = LinearModel(np.asarray(P.A), np.asarray(P.B), np.asarray(P.C), float(P.dt), "zoh")
    asked = []

    def identify(sensor, l0, pole_model, samples, root):
        asked.append(samples)
        return truth, min(samples, 1234)

    monkeypatch.setattr(conjecture_budgets.mpc_design, "identify", identify)
    monkeypatch.setattr(conjecture_budgets, "load_cell", lambda *a: CellData("cell", [], "bags-digest"))
    store, grid = str(tmp_path / "rows.jsonl"), dict(positions_m=(0.0,), angles_deg=(0.0,))
    rows = conjecture_budgets.budget_rows("true", 1.0, (500, 2000), episodes=2, store=store, **grid)
    assert asked == [500, 500, 2000, 2000] and [r["samples"] for r in rows] == [500, 500, 1234, 1234]
    assert [r["controller"] for r in rows] == ["mpc", "scheduled"] * 2 and all(r["mean_reward"] > 0 for r in rows)
    shipped = conjecture.shipped_controller("mpc", "true", 1.0)
    ctrl, _ = conjecture_budgets.budget_controller("scheduled", "true", 1.0, 500)
    assert ctrl.weights == shipped.weights and (ctrl.model.A == truth.A).all()
    assert conjecture_budgets.budget_rows("true", 1.0, (500, 2000), episodes=2, store=store, **grid) == rows
    assert len(asked) == 5  # the second call came from the store (the budget_controller call above made the 5th)
    checks = conjecture_report.target_check([row("sac", sensor="true")], [])
    assert checks == []  # the target is checked on the RGB cells only


def test_sacs_samples_axis_measures_each_snapshot_of_a_run_and_is_not_a_candidate(tmp_path, monkeypatch):
    """A <policy>_snapshots/ directory (train_sac.py --snapshot-every): one row per snapshot, its
    samples the env steps it had trained, kept in the store; the target check leaves SAC's
    snapshots out (they are the other side of the axis) and the table names them."""
    import shutil

    from cartpole_control.sac.policy import POLICY_DIR

    shots = tmp_path / "sac_true_l0_1.00_snapshots"
    shots.mkdir()
    shutil.copy(f"{POLICY_DIR}/sac_true_l0_1.00_critic-z_raw_u0.zip", shots / "steps_0010000.zip")  # two policies
    shutil.copy(f"{POLICY_DIR}/sac_true_l0_1.00.zip", shots / "steps_0030000.zip")                # of the cell
    (shots / "index.json").write_text(json.dumps({
        "sensor": "true", "fixation": 1.0, "pole_model": "point_mass", "command": "cmd", "seed": 0,
        "snapshots": [{"env_steps": 10000, "file": "steps_0010000.zip"}, {"env_steps": 30000, "file": "steps_0030000.zip"}]}))
    store, grid = str(tmp_path / "rows.jsonl"), dict(positions_m=(0.0,), angles_deg=(0.0,))
    rows = sac_snapshots.sac_snapshot_rows(str(shots), episodes=2, store=store, **grid)
    assert [(r["controller"], r["samples"], r["budget"]) for r in rows] == [("sac", 10000, 10000), ("sac", 30000, 30000)]
    # the shipped policy balances from rest; the z-alone one (41.8 in the ladder) does not
    assert rows[1]["roa"]["steps"][0][0] == 500 > rows[0]["roa"]["steps"][0][0] and "cmd" in rows[0]["data"]
    monkeypatch.setattr(sac_snapshots, "measure_controller", lambda *a, **k: (_ for _ in ()).throw(AssertionError))
    assert sac_snapshots.sac_snapshot_rows(str(shots), episodes=2, store=store, **grid) == rows
    rgb = [{**r, "sensor": "rgb"} for r in rows]
    assert conjecture_report.target_check([row("sac", samples=100_000)], rgb) == []
    lines = conjecture_report.report_lines([row("sac", samples=100_000)], "cmd", rgb)
    assert any(line.startswith("| rgb | 1.0 | SAC (snapshot) | 10,000 |") for line in lines)
    with pytest.raises(ValueError, match="index.json"):
        sac_snapshots.read_snapshots(str(tmp_path))


def test_the_report_tables_realtime_runs_against_the_target(tmp_path):
    """realtime/<controller>_<sensor>_l0_<l0>.json (run_graph.py's line): met only with 10,000
    steps or more and no missed period; lockstep lines are not realtime runs."""
    (tmp_path / "realtime").mkdir()
    base = {"mode": "realtime", "late_commands": 3, "achieved_rate_hz": 49.99, "scheduler": "SCHED_FIFO",
            "latency_ms": {"p50": 2.5, "p99": 3.5, "max": 19.6}, "step_lag_ms": {"p99": 0.2, "max": 22.3},
            "mean_reward": 300.0, "episodes": 40}
    for name, steps, missed in (("mpc_rgb_l0_0.80", 12923, 1), ("scheduled_rgb_l0_0.80", 15795, 0),
                                ("scheduled_rgb_l0_1.00", 9000, 0)):
        (tmp_path / "realtime" / f"{name}.json").write_text(json.dumps({**base, "steps": steps, "missed_periods": missed}))
    (tmp_path / "realtime" / "mpc_true_l0_1.00.json").write_text(json.dumps({**base, "mode": "lockstep", "steps": 1,
                                                                            "missed_periods": 0}))
    conjecture_report.write([row("sac", samples=100_000), row("mpc")], str(tmp_path), "cmd")
    d = json.loads((tmp_path / "conjecture.json").read_text())
    assert [(r["controller"], r["l0"], r["met"]) for r in d["realtime"]] == [
        ("mpc", 0.8, False), ("scheduled", 0.8, True), ("scheduled", 1.0, False)]
    md = (tmp_path / "conjecture.md").read_text()
    assert "| MPC | rgb | 0.8 | SCHED_FIFO | 12,923 | 1 | 3 | 49.99 | 2.50 / 3.50 / 19.6 | 0.20 / 22.3 | missed |" in md
