"""Tab. 1 by the paper's protocol (cartpole_sim/experiments/paper_protocol.py): the order choice, the
controllers it writes, the sweep cells that run them, and the entries of paper_protocol.json."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from cartpole_sim.experiments import paper_protocol as pp
from cartpole_control.sysid.cell_data import CellData
from cartpole_control.synthesis.hinf import HinfController
from cartpole_control.studies.result_cache import ResultCache
from cartpole_sim.experiments.sweep import Cell, cell_inputs
from test_sysid import linear_episodes

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_choose_order_takes_the_most_often_stable_p_and_the_smaller_on_a_tie():
    rows = [{"p": p, "stable": s} for p, stables in ((10, [0, 0, 1]), (20, [1, 1, 0]), (40, [1, 0, 1]), (60, [1, 1, 1]))
            for s in stables]
    assert pp.choose_order(rows) == 60
    assert pp.choose_order([r for r in rows if r["p"] != 60]) == 20  # 20 and 40 both 2 of 3


def test_median_se_is_zero_without_spread_and_grows_with_it():
    assert pp.median_se([500.0] * 7) == 0.0
    narrow, wide = pp.median_se([100, 101, 102, 103, 104, 105, 106]), pp.median_se([0, 50, 100, 150, 200, 250, 300])
    assert 0 < narrow < wide and wide == pytest.approx(50 * narrow, rel=1e-9)  # scale-equivariant


def _rows(pipeline="paper", sensor="true", l0=1.0, stable=(True, False, True), controllers=(True, True, False)):
    return [{"sensor": sensor, "fixation": l0, "pole_model": "point_mass", "pipeline": pipeline, "dataset": k,
             "samples": 20000, "fit": {"variant": "appendix_b"}, "stable": s, "max_angle_deg": 2.0 * k if s else 0.0,
             "controller": {} if c else None} for k, (s, c) in enumerate(zip(stable, controllers))]


def _record(pipeline, k, reward, sensor="true", l0=1.0):
    return {"sensor": sensor, "fixation": l0, "pole_model": "point_mass", "label": f"{pipeline}_ds{k}",
            "mean_reward": reward, "episodes": 100}


def test_protocol_entries_follow_the_issue_schema_and_score_a_missing_controller_zero():
    rows = _rows()
    records = [_record("paper", 0, 300.0), _record("paper", 1, 20.0)]
    best = {"mean_reward": 500.0, "stderr": 0.0}
    (e,) = pp.protocol_entries(rows, records, lambda s, f, pm: best)
    for key in ("sensor", "l0", "samples", "method", "stable", "rewards", "max_angle_deg", "median_reward", "median_se"):
        assert key in e
    assert e["method"] == "arxhk_paper" and e["stable"] == [True, False, True]
    assert e["rewards"] == [300.0, 20.0, 0.0]  # dataset 2 made no controller: it scores 0
    assert e["median_reward"] == 20.0 and e["episodes"] == [100, 100, 0]
    assert e["paper_hinf"] == pytest.approx(380.44) and e["shipped_best"]["mean_reward"] == 500.0
    # a controller not yet run through the graph leaves its cell out, not scored as 0
    assert pp.protocol_entries(rows, records[:1]) == []
    assert "| point mass | arxhk_paper | true | 1.0 | 20,000 | 2/3 |" in pp.protocol_table([e])


def test_a_sweep_cell_runs_a_named_controller_file_and_its_provenance_follows_the_file(tmp_path):
    path = tmp_path / "hinf_true_l0_1.00_ds0.json"
    path.write_text("{}")
    cell = Cell(1.0, "true", "hinf", 0, 5, controller_file=str(path), label="paper_ds0")
    assert cell.key == "hinf_paper_ds0_true_l0_1.00_seed0"
    assert Cell(1.0, "true", "hinf", 0, 5).key == "hinf_true_l0_1.00_seed0"  # shipped cells keep their keys
    before = cell_inputs(cell)
    assert list(before) == [path.name]
    path.write_text('{"changed": 1}')
    assert cell_inputs(cell) != before
    with pytest.raises(ValueError):
        Cell(1.0, "true", "hinf", 0, 5, controller_file=str(path))  # a file without a label


def test_design_controller_writes_a_loadable_controller_caches_it_and_rewrites_a_lost_file(tmp_path):
    trajs = linear_episodes(400, seed=3)  # the exact linearization under the Sec. 3.2 excitation
    cell = CellData("linear", trajs, "digest-of-test-data")
    cache = ResultCache(str(tmp_path / "designs.jsonl"))
    row = pp.design_controller(cache, cell, "true", 1.0, "orders", 0, str(tmp_path / "c"), order=20, samples=5000)
    assert row["samples"] == 5000 and row["fit"] == {"p": 20} and row["epsilon"] == pytest.approx(5e-3)
    path = pp.controller_file(str(tmp_path / "c"), "orders", "true", 1.0, 0)
    assert row["stable"] and row["max_angle_deg"] > 0  # noise-free data: p = 20 stabilizes at l0 = 1.0
    ctrl = HinfController.from_file(path, pole_model="point_mass")
    assert np.isfinite(ctrl.act(0.01))
    with open(path) as fh:
        assert json.load(fh)["pipeline"] == "orders"
    os.remove(path)
    again = pp.design_controller(cache, cell, "true", 1.0, "orders", 0, str(tmp_path / "c"), order=20, samples=5000)
    assert again["key"] == row["key"] and os.path.exists(path)  # from the cache, the file written again
    with pytest.raises(ValueError):
        pp.design_controller(cache, cell, "true", 1.0, "orders", 0, str(tmp_path / "c"))  # needs its order
    cells = pp.protocol_cells([row], str(tmp_path / "c"), episodes=4)
    assert [c.key for c in cells] == ["hinf_orders_ds0_true_l0_1.00_seed0"] and cells[0].controller_file == path


def test_script_pipelines_match_the_module_and_help_answers():
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    try:
        import paper_protocol as script
    finally:
        sys.path.pop(0)
    assert set(script.PIPELINES) == set(pp.PIPELINES)
    out = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "paper_protocol.py"), "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--pipelines" in out.stdout and "--report-only" in out.stdout


def test_report_only_reads_the_newest_stored_row_of_each_design_whatever_code_made_it(tmp_path):
    rows = _rows()
    old = {**rows[0], "key": "old-code", "stable": False}
    path = tmp_path / "designs.jsonl"
    with open(path, "w") as fh:
        for r in [old] + rows + [{"key": "o", "sensor": "true", "p": 20, "dataset": 0, "stable": True}]:
            fh.write(json.dumps(r) + "\n")
        fh.write('{"torn": ')  # a writer killed mid-line
    plan = pp.ProtocolPlan(sensors=("true",), fixations=(1.0,), pipelines=("paper",), datasets=3)
    got, orders = pp.stored_rows(str(path), plan)
    assert [r["dataset"] for r in got] == [0, 1, 2] and got[0]["stable"] is True  # the newer row
    assert orders == [{"key": "o", "sensor": "true", "p": 20, "dataset": 0, "stable": True}]


def test_the_report_checks_issue_31s_targets_from_its_entries():
    """Per plant and pipeline: cells stable on >= 5 of 7, cells at or above the paper within 2 se,
    and the paper's trends, from the entries alone."""
    from cartpole_sim.experiments.paper_protocol import target_lines

    def entry(sensor, l0, stable, median, paper):
        return {"pole_model": "point_mass", "method": "arxhk_x", "sensor": sensor, "l0": l0,
                "stable": [True] * stable + [False] * (7 - stable), "median_reward": median, "median_se": 1.0,
                "paper_hinf": paper}

    lines = target_lines([entry("true", 1.0, 7, 400.0, 380.4), entry("true", 0.9, 4, 100.0, 295.6)])
    assert "stable on >= 5 of 7 datasets in 1 of 2 cells (not: true 0.9 (4/7))" in lines[0]
    assert "at or above the paper within 2 se in 1 of 2 cells (below: true 0.9 (100.0 against 295.6))" in lines[1]
    assert any("worse with lower l0: **held**" in x for x in lines)
