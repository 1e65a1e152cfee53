"""The control report's and the synthesis's parts: the cache keyed on code and input, the
cached designs, the tables, the weights per plant, and a report without its data."""
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import cartpole_control.studies.design_rows as design_rows
from cartpole_control.sysid.cell_data import CellData, MissingData, collect_command, missing_cells, require_cells
from cartpole_control.studies.closed_loop_noise import closed_loop_table
from cartpole_control.studies.control_report import ReportPlan, results_json, ReportRows, run_report, table_name
from cartpole_control.studies.ident_check import roots
from cartpole_control.studies.noise_study import noise_table, noisy
from cartpole_control.sysid.trajectories import trajectories_digest
from cartpole_control.studies.shipped_table import shipped_rows
from cartpole_control.synthesis.shipping import pick_median
from cartpole_control.sysid.trajectories import Trajectory, total_samples
from cartpole_control.studies.tab2 import tab2_document, tab2_markdown, tab2_rows
from cartpole_control.synthesis.weight_selection import chosen_weights, weights_key
from cartpole_sim.plant.episode import EpisodeRules
from cartpole_sim.plant.model import CartpoleParams, output_matrix, zoh_discretization
from cartpole_sim.result_store import ResultStore, cache_key, source_digest, source_files

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def linear_episodes(n_traj: int, seed: int = 0, fixation_m: float = 1.0) -> list[Trajectory]:
    """Episodes of the exact ZOH linearization under u ~ U[-10, 10] N (as test_sysid's)."""
    A, B = zoh_discretization(CartpoleParams())
    C = output_matrix(fixation_m).ravel()
    rules, rng = EpisodeRules(), np.random.default_rng(seed)
    out = []
    for _ in range(n_traj):
        x, xs, us = rules.initial_state(rng), [], []
        for _ in range(rules.max_steps):
            u = rng.uniform(-10, 10)
            xs.append(x)
            us.append(u)
            x = A @ x + B[:, 0] * u
            if rules.failure(x) is not None:
                break
        xs.append(x)
        us.append(np.nan)
        out.append(Trajectory(np.array(xs), np.array(xs) @ C, np.array(us)))
    return out


def cell_of(trajs) -> CellData:
    return CellData("synthetic", trajs, trajectories_digest(trajs))


# --- the cache and its keys ------------------------------------------------------------------

def test_source_digest_ignores_docstrings_and_comments_but_not_code(tmp_path):
    (tmp_path / "m.py").write_text('"""Doc."""\ndef f(x):\n    """Twice."""\n    return 2 * x\n')
    d0 = source_digest(["m.py"], str(tmp_path))
    (tmp_path / "m.py").write_text('"""Reworded."""\n# a comment\ndef f(x):\n    return 2 * x  # same\n')
    assert source_digest(["m.py"], str(tmp_path)) == d0
    (tmp_path / "m.py").write_text('"""Doc."""\ndef f(x):\n    return 3 * x\n')
    assert source_digest(["m.py"], str(tmp_path)) != d0


def test_source_files_expand_a_package_and_refuse_a_missing_path(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("A = 1\n")
    (tmp_path / "pkg" / "notes.txt").write_text("not code")
    assert source_files(["pkg"], str(tmp_path)) == [os.path.join("pkg", "a.py")]
    with pytest.raises(FileNotFoundError, match="gone.py"):
        source_files(["gone.py"], str(tmp_path))


def test_the_design_rows_key_covers_the_synthesis_the_identification_and_the_perception():
    files = source_files(design_rows.DESIGN_ROW_SOURCES)
    for f in ("cartpole_control/synthesis/design.py", "cartpole_control/synthesis/hinf_synthesis.py", "cartpole_control/sysid/n4sid.py",
              "cartpole_control/evaluation/stabilized_angle.py", "cartpole_perception/estimator.py"):
        assert f.replace("/", os.sep) in files


def test_trajectories_digest_is_the_data_not_the_object():
    a = linear_episodes(3, seed=1)
    b = [Trajectory(t.state.copy(), t.z.copy(), t.u.copy()) for t in a]
    assert trajectories_digest(a) == trajectories_digest(b)
    b[1].z[5] += 1e-9
    assert trajectories_digest(a) != trajectories_digest(b)
    assert trajectories_digest(a[:2]) != trajectories_digest(a)


def test_result_cache_persists_skips_a_torn_line_and_writes_nothing_until_put(tmp_path):
    path = str(tmp_path / "sub" / "cache.jsonl")
    c = ResultStore(path)
    assert c.get("k") is None and not os.path.exists(path)
    c.put({"key": cache_key("k", "c1", "d1"), "value": 1.5})
    with open(path, "a") as f:
        f.write('{"key": "torn", "val')  # a kill mid-line
    again = ResultStore(path)
    assert len(again) == 1
    assert again.get("k|code:c1|data:d1")["value"] == 1.5


# --- a cached design ---------------------------------------------------------------------------

@pytest.fixture
def angles(monkeypatch):
    """design_rows.max_angle replaced by a counter returning 1.25 deg (no sim runs)."""
    calls = []

    def fake(K, fixation_m, sensor, iterations=10, params=CartpoleParams()):
        calls.append((fixation_m, sensor, iterations, params.pole_model))
        limits.append(params.force_limit_n)
        return 1.25

    limits = []
    fake.limits = limits

    monkeypatch.setattr(design_rows, "max_angle", fake)
    return calls


def test_design_row_is_computed_once_then_reused_and_recomputed_when_the_code_changes(tmp_path, angles,
                                                                                         monkeypatch):
    cell = cell_of(linear_episodes(40))
    cache = ResultStore(str(tmp_path / "c.jsonl"))
    args = (cache, cell, design_rows.DesignSpec("fullstate", 1.0, 1000, 0, 0.01, ("true",), "true", 3))
    r = design_rows.design_row(*args)
    assert r["stable_with_true"] and r["angles"] == {"true": 1.25} and r["samples"] == 1000
    assert r["hinf_T"] >= r["bound"] > 1.0  # Theorem 1 at l0 = 1 (ZOH: 1.055)
    assert angles == [(1.0, "true", 3, "point_mass")]
    assert design_rows.design_row(*args) == r and len(angles) == 1  # reused
    assert ResultStore(cache.path).get(r["key"]) == r  # and resumable from the file
    monkeypatch.setattr(design_rows, "source_digest", lambda paths: "changedcode0")
    r2 = design_rows.design_row(*args)
    assert r2["key"] != r["key"] and len(angles) == 2  # a changed synthesis is not reused


def test_design_row_keys_on_the_data_and_records_a_budget_too_small_for_the_method(tmp_path, angles):
    cache = ResultStore(str(tmp_path / "c.jsonl"))
    a, b = cell_of(linear_episodes(40, seed=0)), cell_of(linear_episodes(40, seed=1))
    ra = design_rows.design_row(cache, a, design_rows.DesignSpec("fullstate", 1.0, 1000, 0, 0.01, ("true",), "true", 3))
    rb = design_rows.design_row(cache, b, design_rows.DesignSpec("fullstate", 1.0, 1000, 0, 0.01, ("true",), "true", 3))
    assert ra["key"] != rb["key"] and len(angles) == 2
    small = design_rows.design_row(cache, a, design_rows.DesignSpec("n4sid", 1.0, 30, 0, 0.01, ("true",), "true", 3))
    assert small["gamma"] is None and small["angles"] == {} and "error" in small
    assert len(angles) == 2


def test_design_row_with_whole_trajectories_takes_a_seeded_subset(tmp_path, angles):
    trajs = linear_episodes(30)
    cache = ResultStore(str(tmp_path / "c.jsonl"))
    r = design_rows.design_row(cache, cell_of(trajs), design_rows.DesignSpec("fullstate", 1.0, None, 0, 0.01, ("true",),
                                                                             "true", 3, trajectories=10))
    idx = np.random.default_rng(0).permutation(len(trajs))[:10]
    assert r["samples"] == total_samples([trajs[i] for i in idx]) < total_samples(trajs)
    assert "|None|10|0|" in r["key"]


def test_tab2_measures_each_design_with_the_force_clamped_and_not_and_keys_them_apart(tmp_path, angles):
    cell = cell_of(linear_episodes(120))
    cache = ResultStore(str(tmp_path / "c.jsonl"))
    eps, nu = {"true": 0.01, "depth": 1.0}, {"true": 1.0, "depth": 10.0}
    rows = tab2_rows(cache, cell, 1.0, ["true", "depth"], eps, nu, 3)
    assert [(r["method"], r["force_limit_n"]) for r in rows] == [
        ("fullstate", 10.0), ("fullstate", 10.0), ("n4sid", 10.0),
        ("fullstate", math.inf), ("fullstate", math.inf), ("n4sid", math.inf)]
    assert design_rows.max_angle.limits == [10.0] * 3 + [math.inf] * 3  # what the angle trials clamp to
    assert len({r["key"] for r in rows}) == 6 and all("|F inf" in r["key"] for r in rows[3:])
    assert not any("|F " in r["key"] for r in rows[:3])  # the actuator's rows keep their old keys
    assert [table_name(r) for r in rows] == ["tab2"] * 3 + ["tab2_no_force_limit"] * 3
    assert table_name({"method": "arxhk"}) == "fig4"
    out = results_json(ReportRows(designs=rows), eps)
    assert json.loads(json.dumps(out, allow_nan=False)) == out  # strict JSON: no infinity in it
    doc = tab2_document(rows, [1.0], paper={1.0: [7.73, 8.94, 7.05, 7.05]})
    assert doc.count("| 1.0 | 1.25 (7.73) | 1.25 (8.94) | - (7.05) | 1.25 (7.05) |") == 2


def test_without_the_force_clamp_the_image_weights_design_holds_a_larger_angle():
    """The exact plant at l0 = 1 with the image weights (eps 1, nu 10): its first forces on a
    few degrees exceed 10 N, so the clamp, not the controller, bounds its angle (about 3 deg
    clamped, 11 not; README, Tab. 2)."""
    from cartpole_control.studies.basis_study import plant_in_basis
    from cartpole_control.synthesis.design import design, max_angle

    d, rec = design(plant_in_basis(1.0, "physical"), 1.0, 1.0, noise_weight=10.0)
    assert rec["stable_with_true"]
    clamped = max_angle(d.K, 1.0, "true", 6)
    free = max_angle(d.K, 1.0, "true", 6, params=CartpoleParams().with_(force_limit_n=math.inf))
    assert 2.0 < clamped < 4.5 and free > 2 * clamped, (clamped, free)


# --- the tables -------------------------------------------------------------------------------

def test_tab2_markdown_puts_the_paper_beside_ours_and_dashes_what_is_missing():
    rows = [{"tab2": True, "method": "fullstate", "fixation": 1.0, "angles": {"true": 2.5634}, "bound": 1.0551},
            {"tab2": True, "method": "fullstate", "fixation": 1.0, "angles": {"depth": 3.18}, "bound": 1.0551},
            {"tab2": True, "method": "n4sid", "fixation": 1.0, "angles": {"true": 7.119}, "bound": 1.0551}]
    table = tab2_markdown(rows, [1.0, 0.9], paper={1.0: [7.73, 8.94, 7.05, 7.05]})
    assert table.splitlines()[2] == "| 1.0 | 2.56 (7.73) | 3.18 (8.94) | - (7.05) | 7.12 (7.05) | 1.055 |"
    assert len(table.splitlines()) == 3  # no row for l0 = 0.9, which has no designs


def test_noise_table_counts_stable_designs_with_their_median_norm():
    rows = [{"fixation": 1.0, "method": "n4sid", "sigma_m": 0.0, "stable_with_true": True, "hinf_T": 6.0},
            {"fixation": 1.0, "method": "n4sid", "sigma_m": 0.0, "stable_with_true": True, "hinf_T": 8.0},
            {"fixation": 1.0, "method": "n4sid", "sigma_m": 0.0005, "stable_with_true": False, "hinf_T": None}]
    lines = noise_table(rows, [1.0], [0.0, 0.0005]).splitlines()
    assert lines[0] == "| l0 | method | 0 mm | 0.5 mm |"
    assert lines[2] == "| 1.0 | arxhk | - | - |"
    assert lines[3] == "| 1.0 | n4sid | 2/2 (||T|| 7.0) | 0/1 |"


def test_noisy_adds_seeded_white_noise_to_z_only():
    trajs = linear_episodes(5)
    a, b = noisy(trajs, 0.002, 7), noisy(trajs, 0.002, 7)
    err = np.concatenate([n.z - t.z for n, t in zip(a, trajs)])
    assert np.array_equal(np.concatenate([n.z for n in a]), np.concatenate([n.z for n in b]))
    assert 0.0015 < err.std() < 0.0025 and all(np.array_equal(n.state, t.state) for n, t in zip(a, trajs))


def test_closed_loop_table_rows_per_sensor_and_fixation():
    rows = [{"fixation": 1.0, "sensor": "rgb", "controller": "hinf_fullstate_rgb_l0_1.00.json", "sigma_m": s,
             "mean_reward": m, "success_rate": p} for s, m, p in ((0.0, 379.4, 0.7), (0.001, 361.0, 0.65))]
    lines = closed_loop_table(rows, [1.0], ["true", "rgb"], [0.0, 0.001]).splitlines()
    assert lines[2:] == ["| 1.0 | rgb | hinf_fullstate_rgb_l0_1.00.json | 379 (0.70) | 361 (0.65) |"]


def test_roots_sorted_with_three_decimals():
    assert roots([1.0675, 0.5 - 0.1j, 0.5 + 0.1j]) == "+0.500-0.100j +0.500+0.100j +1.067"


def write_controller(directory, name, reward, **extra):
    rec = {"controller": {"A": [[0.0]], "B": [[0.0]], "C": [[0.0]], "D": [[0.0]], "dt_s": 0.02},
           "epsilon": 0.01, "gamma": 300.0, "hinf_T": 6.4, "bound": 1.06, "stable_with_true": True,
           "score": {"mean_reward": reward}, "max_angle_deg": 6.61, **extra}
    with open(os.path.join(directory, name), "w") as f:
        json.dump(rec, f)


def test_shipped_rows_mark_the_best_and_read_only_the_plants_files(tmp_path):
    d = str(tmp_path)
    write_controller(d, "hinf_fullstate_true_l0_1.00.json", 334.0)
    write_controller(d, "hinf_n4sid_true_l0_1.00.json", 500.0, noise_weight=10.0)
    write_controller(d, "hinf_n4sid_true_l0_1.00_rod.json", 384.0, pole_model="uniform_rod")
    rows = shipped_rows([1.0], directory=d)
    assert rows == ["| true | 1.0 | fullstate | 0.01 | 1 | 300 | 6.40 | 1.06 | 334 | 6.61 |  |",
                    "| true | 1.0 | n4sid | 0.01 | 10 | 300 | 6.40 | 1.06 | 500 | 6.61 | yes |"]
    rod = shipped_rows([1.0], "uniform_rod", d)
    assert rod == ["| true | 1.0 | n4sid | 0.01 | 1 | 300 | 6.40 | 1.06 | 384 | 6.61 | yes |"]


def test_results_json_leaves_out_the_cache_bookkeeping():
    rows = ReportRows(designs=[{"fixation": 1.0, "method": "n4sid", "samples": 20000, "dataset": 0, "gamma": 2.0,
                                "hinf_T": 6.0, "bound": 1.05, "angles": {"true": 7.1}, "tab2": True}],
                      noise=[{"key": "k", "legacy_key": "o", "migrated": "m", "pole_model": "point_mass",
                              "fixation": 1.0, "method": "n4sid", "sigma_m": 0.0, "stable_with_true": True}])
    out = results_json(rows, {"true": 0.01})
    assert out["rows"] == [{"fixation": 1.0, "sensor": "true", "method": "n4sid", "samples": 20000, "dataset": 0,
                            "gamma": 2.0, "hinf_T": 6.0, "bound": 1.05, "max_angle_deg": 7.1, "table": "tab2"}]
    assert out["noise_study"] == [{"fixation": 1.0, "method": "n4sid", "sigma_m": 0.0, "stable_with_true": True}]


# --- weights and the plant ---------------------------------------------------------------------

def test_chosen_weights_per_plant_with_the_papers_where_unchosen(tmp_path):
    path = str(tmp_path / "epsilon.json")
    with open(path, "w") as f:
        json.dump({"true": {"epsilon": 0.01}, "depth": {"epsilon": 1.0, "noise_weight": 10.0},
                   "true_rod": {"epsilon": 0.1, "noise_weight": 1.0}}, f)
    eps, nu = chosen_weights("point_mass", path)
    assert eps == {"true": 0.01, "depth": 1.0, "rgb": 1e-6} and nu == {"true": 1.0, "depth": 10.0, "rgb": 1.0}
    eps, nu = chosen_weights("uniform_rod", path)
    assert eps == {"true": 0.1, "depth": 1e-6, "rgb": 1e-6} and nu["true"] == 1.0
    assert weights_key("rgb", "uniform_rod") == "rgb_rod" and weights_key("rgb") == "rgb"


def test_the_papers_weights_file_holds_appendix_e_for_both_plants_and_tab2_names_its_source():
    """--weights cartpole_control/controllers/paper_weights.json: Appendix E's epsilon and
    Appendix C's nu = 1 on either plant, whatever epsilon.json chose; tab2.md says which file."""
    from cartpole_control.studies.control_report import weights_source
    from cartpole_control.synthesis.hinf_synthesis import PAPER_EPSILON
    from cartpole_control.synthesis.weight_selection import WEIGHTS_FILE

    paper = os.path.join(os.path.dirname(WEIGHTS_FILE), "paper_weights.json")
    for plant in ("point_mass", "uniform_rod"):
        assert chosen_weights(plant, paper) == (PAPER_EPSILON, {"true": 1.0, "depth": 1.0, "rgb": 1.0})
    assert chosen_weights("point_mass")[0] != PAPER_EPSILON  # epsilon.json chose others
    assert weights_source(WEIGHTS_FILE) == "controllers/epsilon.json"
    assert weights_source(paper) == "controllers/paper_weights.json"
    assert weights_source("/tmp/w.json") == "/tmp/w.json"  # a file outside the package: its path
    rows = [{"tab2": True, "method": "fullstate", "fixation": 1.0, "angles": {"true": 7.59}, "bound": 1.0}]
    assert "from controllers/epsilon.json, tested" in tab2_document(rows, [1.0], paper={})
    assert "from controllers/paper_weights.json, tested" in tab2_document(rows, [1.0], {}, weights_source(paper))


def test_pick_median_ships_the_median_or_the_best_that_gave_a_controller():
    runs = [(100.0, 0, "d0", {}, None), (300.0, 1, "d1", {}, None), (200.0, 2, "d2", {}, None)]
    assert pick_median(runs)[1] == 2
    assert pick_median(runs + [(400.0, 3, "d3", {}, None)])[1] == 1  # upper median of 4: 300
    no = [(-1.0, 0, None, None, None), (-1.0, 1, None, None, None), (50.0, 2, "d2", {}, None)]
    assert pick_median(no)[1] == 2
    assert pick_median([(-1.0, 0, None, None, None)]) is None


# --- no data: a message naming the command, nothing written ------------------------------------

def test_missing_cells_name_the_collect_command_of_the_plant(tmp_path):
    (tmp_path / "true_l0_1.00").mkdir()
    cells = [("true", 1.0), ("true", 0.9), ("depth", 0.9), ("true", 0.9)]
    assert missing_cells(str(tmp_path), cells) == [("true", 0.9), ("depth", 0.9)]
    assert missing_cells(str(tmp_path), [("true", 1.0)], "uniform_rod") == [("true", 1.0)]
    assert collect_command([("true", 0.9), ("depth", 0.9)], "uniform_rod") == \
        "python scripts/collect_sysid.py --fixations 0.9 --sensors true depth --pole-model uniform_rod"
    with pytest.raises(MissingData, match="depth_l0_0.90.*scripts/collect_sysid.py"):
        require_cells(str(tmp_path), cells)


def test_a_report_missing_one_fig4_cell_computes_and_writes_nothing(tmp_path):
    (tmp_path / "bags" / "true_l0_1.00").mkdir(parents=True)
    plan = ReportPlan(fixations=[1.0], sensors=["true"], fig4_sensors=["depth"], bags_root=str(tmp_path / "bags"),
                      out=str(tmp_path / "out"), cache=str(tmp_path / "cache.jsonl"))
    with pytest.raises(MissingData, match="--sensors depth"):
        run_report(plan)
    assert not os.path.exists(plan.out) and not os.path.exists(plan.cache)


def snapshot(directory):
    """Every file under `directory` (subdirectories too: reports/control/rod/) with its bytes and mtime."""
    out = {}
    for root, _, files in os.walk(directory):
        for f in files:
            path = os.path.join(root, f)
            out[os.path.relpath(path, directory)] = (open(path, "rb").read(), os.stat(path).st_mtime_ns)
    return dict(sorted(out.items()))


def test_control_report_script_without_bags_exits_nonzero_naming_collect_sysid_and_keeps_the_reports(tmp_path):
    out = str(tmp_path / "control")
    shutil.copytree(os.path.join(ROOT, "reports", "control"), out)
    before = snapshot(out)
    empty = tmp_path / "empty_bags"
    empty.mkdir()
    cache = str(tmp_path / "cache" / "cache.jsonl")
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "control_report.py"), "--bags-root", str(empty),
                        "--out", out, "--cache", cache, "--sensors", "true", "depth", "rgb", "--json"],
                       capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
    assert p.returncode == 2, p.stderr
    assert "python scripts/collect_sysid.py --fixations 1 0.9 0.8 0.7 --sensors true" in p.stderr
    assert "nothing was written" in p.stderr and p.stdout == ""
    assert snapshot(out) == before and not os.path.exists(os.path.dirname(cache))


def test_control_report_script_refuses_a_missing_weights_file_before_writing(tmp_path):
    out = tmp_path / "control"
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "control_report.py"), "--out", str(out),
                        "--weights", str(tmp_path / "nope.json")], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--weights: no such file" in p.stderr, p.stderr
    assert not out.exists()


def test_synthesize_script_without_bags_exits_2_naming_collect_sysid_for_the_rod(tmp_path):
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "synthesize.py"), "--bags-root", str(tmp_path),
                        "--out", str(tmp_path / "controllers"), "--fixations", "0.9", "--pole-model", "uniform_rod"],
                       capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
    assert p.returncode == 2
    assert "true_l0_0.90_rod" in p.stderr
    assert "python scripts/collect_sysid.py --fixations 0.9 --sensors true --pole-model uniform_rod" in p.stderr
    assert not os.path.exists(tmp_path / "controllers")
