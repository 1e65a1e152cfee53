"""Sweeps: cells through the graph on both backends, resume, isolation, graph vs in-process."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from cartpole_sim.plant.episode import score
from cartpole_sim.experiments.sweep import Cell, SweepOptions, grid, rewards_from_bag, run_sweep, sweep_store
from interrupt_sweep import interrupt_after_first_cell

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_grid_order_keys_and_score():
    cells = grid([1.0, 0.9], ["true"], ["hinf", "sac"], [0, 1], 5)
    assert len(cells) == 8 and len({c.key for c in cells}) == 8
    assert cells[0] == Cell(1.0, "true", "hinf", 0, 5) and cells[0].key == "hinf_true_l0_1.00_seed0"
    s = score([500, 100, 300, 500])
    assert s["mean_reward"] == 350 and s["success_rate"] == 0.5 and s["p50"] == 400
    with pytest.raises(ValueError):
        score([])


def test_store_skips_a_torn_line(tmp_path):
    store = sweep_store(str(tmp_path))
    store.put({"key": "a", "mean_reward": 1.0})
    with open(store.path, "a") as f:
        f.write('{"key": "b", "mean_')  # a writer killed mid-line
    assert list(store.load()) == ["a"]


def _cells():
    # two cells with the same topics: H-infinity on true z, two seeds
    return grid([1.0], ["true"], ["hinf"], [0, 1], 3)


@pytest.mark.slow  # about 1-2 minutes: run with -m slow
def test_two_cells_in_parallel_do_not_hear_each_other_and_agree_with_ray(tmp_path):
    """Two graphs with identical topics run at once (each on its own ROS_DOMAIN_ID): each bag
    holds exactly its own episodes and no force from the other graph reached a sim (stale
    forces would count it). The same cells on a local Ray instance give the same rewards."""
    seen = []  # (steps of finished cells, steps the running cells report) at each progress call
    finished = [0]
    local = run_sweep(_cells(), str(tmp_path / "local"), SweepOptions("local", workers=2),
                      on_result=lambda r: finished.__setitem__(0, finished[0] + r["steps"]),
                      on_progress=lambda running: seen.append((finished[0], running)))
    assert [r["key"] for r in local] == [c.key for c in _cells()]
    total = sum(r["steps"] for r in local)
    assert seen and all(f + running <= total for f, running in seen), (seen, total)  # nothing counted twice
    assert seen[-1] == (total, 0)
    assert len({r["domain_id"] for r in local}) == 2
    for r in local:
        assert r["episodes"] == 3 and r["stale_forces"] == 0 and r["lockstep_timeouts"] == 0
        assert r["bag"].startswith(str(tmp_path / "local" / "bags"))
        assert rewards_from_bag(r["bag"]) == r["rewards"]
    remote = run_sweep(_cells(), str(tmp_path / "ray"), SweepOptions("ray"))
    assert [r["rewards"] for r in remote] == [r["rewards"] for r in local]
    assert len(sweep_store(str(tmp_path / "ray")).load()) == 2


def test_an_interrupted_sweep_resumes_without_rerunning_finished_cells(tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, os.path.join(ROOT, "scripts", "sweep.py"), "--fixations", "1.0", "0.9",
           "--sensors", "true", "--controllers", "hinf", "--episodes", "3", "--workers", "1", "--out", str(out),
           "--bags", str(tmp_path / "bags"), "--store", str(tmp_path / "store")]
    store = sweep_store(str(tmp_path / "store"))
    first = interrupt_after_first_cell(cmd, store, wait_s=120)
    assert len(first) == 1
    assert 0 < next(iter(first.values()))["startup_s"] < 120  # launch to first frame [s]
    rc = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=300)
    assert rc.returncode == 0, rc.stderr[-2000:]
    with open(store.path) as f:
        keys = [json.loads(line)["key"] for line in f]
    assert len(keys) == len(set(keys)) == 2  # the finished cell was not run again
    for k, rec in first.items():
        assert store.load()[k] == rec
    report = json.loads(rc.stdout.strip().splitlines()[-1])
    assert [c["fixation"] for c in report["cells"]] == [1.0, 0.9]
    assert {"mean_reward", "success_rate", "p25", "p50", "p75", "bound", "hinf_T"} <= set(report["cells"][0])
    assert report["cells"][0]["paper_mean_reward"] == 380.44  # Tab. 1, H-infinity, true z, l0 = 1.0
    for name in ("results.json", "summary.json", "tab1.md", "fig2.png"):
        assert (out / name).stat().st_size > 0
    assert not (out / "cells.jsonl").exists()  # the store is kept out of the report
    saved = json.loads((out / "results.json").read_text())
    assert isinstance(saved, list) and saved == report["cells"]
    assert any(t["trend"] == "worse with lower l0" for t in report["trends"])


@pytest.mark.slow  # about 1-2 minutes: run with -m slow
def test_graph_and_in_process_env_agree_within_sampling_error(tmp_path):
    """The cross-check: H-infinity on true z and on depth images and the shipped SAC policy on
    true z, at l0 = 1.0, through the graph (the SAC node as a real process) and through the
    Gymnasium env from the same seed; the means agree within three standard errors of their
    difference (plus one step)."""
    from cartpole_control.sac.z_history_env import env_episodes
    from cartpole_control.studies.shipped_controllers import shipped_controller
    from cartpole_control.sac.z_history_env import ZHistoryEnv

    cells = grid([1.0], ["true", "depth"], ["hinf"], [3], 8) + grid([1.0], ["true"], ["sac"], [3], 8)
    graph = run_sweep(cells, str(tmp_path), SweepOptions("local", workers=1))
    for cell, rec in zip(cells, graph):
        env = ZHistoryEnv(cell.sensor, cell.fixation)
        try:
            ctrl = shipped_controller(cell.controller, cell.sensor, cell.fixation)
            mine = env_episodes(env, ctrl, cell.episodes, cell.seed)
        finally:
            env.close()
        a, b = score(rec["rewards"]), score(mine)
        tol = 3 * np.hypot(a["stderr"], b["stderr"]) + 1
        assert abs(a["mean_reward"] - b["mean_reward"]) <= tol, (cell.key, rec["rewards"], mine)


def test_missing_shipped_models_stop_the_sweep_with_their_names(tmp_path):
    """A cell without its shipped models (l0 = 0.55 has none) exits 2 before any graph starts,
    naming each missing file and the script that makes it."""
    cmd = [sys.executable, os.path.join(ROOT, "scripts", "sweep.py"), "--fixations", "0.55",
           "--sensors", "depth", "--controllers", "sac", "hinf", "--out", str(tmp_path)]
    rc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert rc.returncode == 2
    for name in ("depth_l0_0.55.pt", "sac_depth_l0_0.55.zip", "train_perception.py", "train_sac.py", "synthesize.py"):
        assert name in rc.stderr, rc.stderr
    assert not (tmp_path / "cells.jsonl").exists()


def test_a_stored_cell_is_reused_only_with_the_same_code_and_shipped_files(tmp_path):
    from cartpole_sim.experiments.sweep import cell_inputs, cells_to_run, code_version, provenance

    cells = grid([1.0], ["true", "depth"], ["hinf"], [0], 3)
    code = code_version()
    assert len(code) == 12 and all(c in "0123456789abcdef" for c in code)
    inputs = cell_inputs(cells[1])
    assert set(inputs) == {"depth_l0_1.00.pt", os.path.basename(
        __import__("cartpole_control.synthesis.hinf", fromlist=["x"]).controller_path("depth", 1.0))}
    current = {c.key: provenance(c, code) for c in cells}
    done = {cells[0].key: {"provenance": current[cells[0].key]},
            cells[1].key: {"provenance": {**current[cells[1].key], "code": "0" * 16}}}  # other code
    assert cells_to_run(cells, done, current) == [(1, cells[1])]
    assert cells_to_run(cells, {}, current) == [(0, cells[0]), (1, cells[1])]
    done[cells[1].key] = {"provenance": {**current[cells[1].key], "inputs": {**inputs, "depth_l0_1.00.pt": "x"}}}
    assert cells_to_run(cells, done, current) == [(1, cells[1])]  # a retrained CNN reruns the cell
    assert cells_to_run(cells, {c.key: {} for c in cells}, current) == [(0, cells[0]), (1, cells[1])]
    done[cells[1].key] = {"provenance": current[cells[1].key], "valid": False}  # heard another run
    assert cells_to_run(cells, done, current) == [(1, cells[1])]


def test_the_code_digest_changes_with_the_code_and_not_with_its_docstrings_or_comments(tmp_path):
    """What keys a stored cell (sweep.code_version is source_digest over the packages): a new
    docstring or comment reuses the cells, any change to the code reruns them."""
    from cartpole_sim.result_store import source_digest

    (tmp_path / "pkg").mkdir()
    module = tmp_path / "pkg" / "m.py"
    digests = []
    for i, text in enumerate(['"""A docstring."""\nX = 1  # a comment\n', '"""Another."""\nX = 1\n', "X = 2\n"]):
        module.write_text(text)
        os.utime(module, ns=(i * 10**9, i * 10**9))  # the digest caches a file by (mtime, size)
        digests.append(source_digest(["pkg"], str(tmp_path)))
    assert digests[0] == digests[1] != digests[2]


def test_a_run_that_heard_another_runs_messages_is_invalid_and_run_again():
    from cartpole_sim.experiments.sweep import MAX_ATTEMPTS, until_valid

    runs = iter([{"foreign_total": 4, "domain_id": 7, "run_id": "run_a", "mean_reward": 500.0,
                  "foreign_messages": {"sim": {"/cartpole/force": 4}}},
                 {"foreign_total": 0, "domain_id": 9, "run_id": "run_b"}])
    summary, invalid = until_valid(lambda: next(runs))
    assert summary["run_id"] == "run_b"
    assert invalid == [{"domain_id": 7, "run_id": "run_a", "foreign_total": 4,
                        "foreign_messages": {"sim": {"/cartpole/force": 4}}, "mean_reward": 500.0}]
    calls = []
    summary, invalid = until_valid(lambda: calls.append(1) or {"foreign_total": 1})
    assert len(calls) == MAX_ATTEMPTS and summary["foreign_total"] == 1  # stays invalid: stored so
    assert len(invalid) == MAX_ATTEMPTS - 1


def test_more_parallel_cells_than_safe_domain_ids_are_refused(tmp_path):
    from cartpole_sim.runtime.domains import POOL

    assert POOL.start >= 0 and POOL.stop - 1 <= 101  # ROS 2's safe range on Linux
    with pytest.raises(ValueError, match="ROS_DOMAIN_IDs"):
        run_sweep(_cells(), str(tmp_path), SweepOptions(workers=len(POOL) + 1))
    assert not (tmp_path / "cells.jsonl").exists()


def test_a_sac_recipe_runs_through_the_key_the_node_parameters_and_the_report():
    from cartpole_sim.experiments.sweep import controller_params
    from cartpole_sim.experiments.sweep_report import aggregate, trends

    cells = grid([1.0], ["true"], ["hinf", "sac"], [0], 5, sac_recipe="paper")
    hinf, sac = cells
    assert hinf.key == "hinf_true_l0_1.00_seed0" and controller_params(hinf) == {}
    assert sac.key == "sac_paper_true_l0_1.00_seed0" and controller_params(sac) == {"recipe": "paper"}
    with pytest.raises(ValueError):
        Cell(1.0, "true", "hinf", 0, 5, sac_recipe="paper")  # a recipe is for sac cells
    base = {"fixation": 1.0, "sensor": "true", "controller": "sac", "pole_model": "point_mass", "seed": 0,
            "steps": 10, "steps_per_s": 100.0}
    records = [{**base, "rewards": [500] * 4}, {**base, "sac_recipe": "paper", "rewards": [20] * 4},
               {**base, "fixation": 0.8, "sac_recipe": "paper", "rewards": [500] * 4}]
    got = {(x["fixation"], x["series"]): x["mean_reward"] for x in aggregate(records)}
    assert got == {(1.0, "sac"): 500.0, (1.0, "sac (paper)"): 20.0, (0.8, "sac (paper)"): 500.0}
    (t,) = [t for t in trends(aggregate(records)) if t["controller"] == "sac (paper)"]
    assert not t["held"]  # the paper recipe is better at 0.8 than at 1.0: the trend is checked per recipe


def test_an_mpc_cell_depends_on_its_shipped_controller_and_names_the_command_when_it_is_missing():
    """--controllers mpc (issue 35): the cell's provenance holds the shipped mpc_<cell>.json, and
    a cell whose controller is not shipped is named with scripts/design_mpc.py."""
    from cartpole_sim.experiments.sweep import cell_inputs
    from cartpole_sim.experiments.sweep_report import missing_models

    shipped = Cell(1.0, "true", "mpc", 0, 5)
    assert list(cell_inputs(shipped)) == ["mpc_true_l0_1.00.json"]
    assert cell_inputs(shipped)["mpc_true_l0_1.00.json"] != "missing"
    absent = Cell(0.55, "true", "mpc", 0, 5)
    assert missing_models([shipped]) == []
    assert missing_models([absent]) == [
        os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "cartpole_control", "controllers",
                     "mpc_true_l0_0.55.json") + " (made by scripts/design_mpc.py --sensors true --fixations 0.55)"]
