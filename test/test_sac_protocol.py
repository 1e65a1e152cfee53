"""SAC by the paper's protocol (cartpole_control/sac/protocol.py): the rungs, what it reads."""
import json
import os

import pytest

from cartpole_control.sac import episode_log
from cartpole_control.sac import protocol as sp
from cartpole_control.sac.training import policy_stem
from cartpole_sim.cells import SAC_RECIPES, sac_file


def _write(stem, env_steps, reward, trained_on=None):
    record = {"env_steps": env_steps, "budget": {"env_steps": 100000}, "stopped_early": None,
              "evaluation": {"episodes": 20, "mean_reward": reward, "success_rate": reward / 500}}
    if trained_on:
        record["trained_on"] = {"sensor": trained_on}
    os.makedirs(os.path.dirname(stem), exist_ok=True)
    with open(stem + ".json", "w") as fh:
        json.dump(record, fh)


def test_the_ladder_runs_from_the_paper_recipe_to_the_shipped_one():
    names = [os.path.basename(policy_stem("true", 1.0, sp.rung_config(r))) for r, _ in sp.RUNGS]
    assert names[0] + ".zip" == sac_file("true", 1.0, recipe="paper")  # the sweep's --sac-recipe paper
    assert names[-1] + ".zip" == sac_file("true", 1.0)  # the shipped policy
    assert len(set(names)) == len(names) == 4
    assert SAC_RECIPES["paper"] in names[0]


def test_ladder_and_protocol_entries_read_the_runs_and_skip_transfers(tmp_path):
    d = str(tmp_path)
    _write(policy_stem("true", 1.0, sp.rung_config("paper", policy_dir=d)), 64000, 480.0)
    _write(policy_stem("true", 1.0, sp.rung_config("+ own past forces", policy_dir=d)), 40000, 500.0)
    _write(policy_stem("depth", 1.0, sp.rung_config("paper", policy_dir=d)), 30000, 500.0, trained_on="true")
    ladder = sp.ladder_entries(("true", "depth"), (1.0,), policy_dir=d)
    assert [(e["sensor"], e["rung"], e["env_steps"]) for e in ladder] == [("true", "paper", 64000),
                                                                          ("true", "+ own past forces", 40000)]
    table = sp.ladder_table(ladder)
    assert "| true | 1.0 | point mass | 480.0 (0.96) at 64,000 | - | 500.0 (1.00) at 40,000 | - |" in table
    sweep = [{"controller": "sac", "sac_recipe": "paper", "sensor": "true", "fixation": 1.0, "pole_model": "point_mass",
              "episodes": 100, "mean_reward": 470.0, "success_rate": 0.9, "stderr": 5.0},
             {"controller": "sac", "sensor": "true", "fixation": 1.0, "episodes": 100, "mean_reward": 500.0,
              "success_rate": 1.0, "stderr": 0.0}]  # the shipped recipe's cell is not the paper column
    (e,) = sp.protocol_entries(sweep, policy_dir=d)
    assert e["env_steps"] == 64000 and e["mean_reward"] == 470.0 and e["paper_mean_reward"] == 500.0
    assert e["critic"] == "z history" and e["trained_on"] == "true"


def test_a_transferred_rung_is_read_from_the_extra_directory_trained_on_the_cell(tmp_path):
    shipped, ladder_dir = str(tmp_path / "policies"), str(tmp_path / "ladder")
    last = "+ difference basis (shipped)"
    _write(policy_stem("depth", 1.0, sp.rung_config(last, policy_dir=shipped)), 31000, 500.0, trained_on="true")
    assert sp.ladder_entries(("depth",), (1.0,), policy_dir=shipped, extra_dirs=(ladder_dir,)) == []
    _write(policy_stem("depth", 1.0, sp.rung_config(last, policy_dir=ladder_dir)), 42000, 490.0)
    (e,) = sp.ladder_entries(("depth",), (1.0,), policy_dir=shipped, extra_dirs=(ladder_dir,))
    assert (e["rung"], e["env_steps"], e["mean_reward"]) == (last, 42000, 490.0)
    assert e["policy"].endswith(os.path.join("ladder", "sac_depth_l0_1.00.zip"))


def test_training_curve_averages_each_10k_steps_and_the_table_shows_it(tmp_path):
    stem = policy_stem("true", 1.0, sp.rung_config("paper", policy_dir=str(tmp_path)))
    _write(stem, 25000, 480.0)
    with open(stem + "_episodes.csv", "w") as fh:
        fh.write("episode,env_steps,reward,wall_s\n1,4000,10,1\n2,9000,30,2\n3,19000,100,3\n4,25000,300,4\n")
    assert sp.training_curve(stem) == [20.0, 100.0, 300.0]
    (e,) = sp.ladder_entries(("true",), (1.0,), policy_dir=str(tmp_path))
    assert "| true | 1.0 | point mass | paper | 20 | 100 | 300 |" in sp.curves_table([e])


def test_rung_gains_add_up_to_the_shipped_reward_and_skip_incomplete_cells(tmp_path):
    d = str(tmp_path)
    for rung, reward in zip([r for r, _ in sp.RUNGS], (60.0, 200.0, 450.0, 500.0)):
        _write(policy_stem("true", 0.8, sp.rung_config(rung, policy_dir=d)), 50000, reward)
    _write(policy_stem("true", 1.0, sp.rung_config("paper", policy_dir=d)), 64000, 480.0)  # one rung only
    ladder = sp.ladder_entries(("true",), (1.0, 0.8), policy_dir=d)
    (g,) = sp.rung_gains(ladder)
    assert (g["sensor"], g["l0"]) == ("true", 0.8)
    assert list(g["gains"].values()) == [60.0, 140.0, 250.0, 50.0]
    assert sum(g["gains"].values()) == 500.0
    assert "| true | 0.8 | point mass | 60.0 | +140.0 | +250.0 | +50.0 |" in sp.gains_table([g])
    png = tmp_path / "ladder.png"
    sp.ladder_figure(ladder, str(png))
    assert png.stat().st_size > 10_000


def test_training_trend_reads_the_first_and_last_10k_steps_of_the_episode_log(tmp_path):
    stem = str(tmp_path / "sac_true_l0_0.70_critic-z_raw_u0_rod")
    assert sp.training_trend(stem) is None
    # episodes of 25 steps for 20,000 steps, then of 100 steps for 20,000 more
    rows, steps = [], 0
    for k in range(1, 1001):
        reward = 25.0 if steps < 20_000 else 100.0
        steps += int(reward)
        rows.append((k, steps, reward, 0.0))
        if steps >= 40_000:
            break
    episode_log.write_log(stem + "_episodes.csv", rows)
    t = sp.training_trend(stem)
    assert t == {"episodes": len(rows), "first": 25.0, "last": 100.0}


def test_seed_entries_list_each_seed_of_a_cell_run_more_than_once(tmp_path):
    shipped, seeds = str(tmp_path / "policies"), str(tmp_path / "seed{seed}")
    paper = sp.TrainingConfig(**sp.PAPER_RUNG, pole_model="uniform_rod", out_dir=shipped)
    _write(policy_stem("true", 1.0, paper), 100000, 471.1)
    _write(policy_stem("true", 0.7, paper), 60000, 36.1)  # one seed only: not listed
    paper1 = sp.TrainingConfig(**sp.PAPER_RUNG, pole_model="uniform_rod", out_dir=seeds.format(seed=1))
    _write(policy_stem("true", 1.0, paper1), 60000, 500.0)
    (e,) = sp.seed_entries((1,), policy_dir=shipped, seed_dir=seeds)
    assert (e["sensor"], e["l0"], e["plant"]) == ("true", 1.0, "uniform_rod")
    assert [(r["seed"], r["mean_reward"]) for r in e["runs"]] == [(0, 471.1), (1, 500.0)]
    assert "| true | 1.0 | uniform rod | 0: 471.1 (0.94) at 100,000; 1: 500.0 (1.00) at 60,000 |" in sp.seeds_table([e])


def test_paper_code_entries_pair_each_last_policy_with_its_selection(tmp_path):
    """A held-actuator cell is listed only with a selection; a paper-actuator run always; the
    selected figures come from the largest K's <stem>_bestK.json."""
    held, act = str(tmp_path / "policies"), str(tmp_path / "actuator")
    held1 = str(tmp_path / "seed1")
    runs = (("held", 1.0, held, 0), ("held", 1.0, held1, 1), ("paper's code", 0.2, act, 0))
    cfg = lambda duty, d: sp.TrainingConfig(**sp.PAPER_RUNG, pole_model="uniform_rod", force_duty=duty, out_dir=d)  # noqa: E731
    _write(policy_stem("true", 0.9, cfg(1.0, held)), 60000, 250.0)  # no selection: not listed
    stem = policy_stem("true", 0.7, cfg(1.0, held))
    _write(stem, 300000, 36.0)
    for k, reward in ((5, 40.0), (20, 61.5)):
        with open(f"{stem}_best{k}.json", "w") as fh:
            json.dump({"selection": {"candidates": [{}] * k, "final": {"evaluation": {"mean_reward": 35.0}},
                                     "chosen": {"episode": 4210, "env_steps": 130000, "running_reward": 38.2,
                                                "evaluation": {"mean_reward": reward, "success_rate": 0.0}}}}, fh)
    _write(policy_stem("true", 1.0, cfg(0.2, act)), 60000, 500.0)
    graphs = tmp_path / "graph"  # run_graph.py's line for the selected policy, named for it
    graphs.mkdir()
    (graphs / (os.path.basename(stem) + "_best20.json")).write_text(
        json.dumps({"mean_reward": 55.5, "success_rate": 0.0, "stderr": 2.25, "episodes": 100, "steps": 5550}))
    stem1 = policy_stem("true", 1.0, cfg(1.0, held1))  # another seed's run, selected, same file names
    _write(stem1, 100000, 400.0)
    with open(f"{stem1}_best5.json", "w") as fh:
        json.dump({"selection": {"candidates": [{}] * 5, "final": {"evaluation": {"mean_reward": 400.0}},
                                 "chosen": {"episode": "final", "env_steps": 100000,
                                            "evaluation": {"mean_reward": 400.0, "success_rate": 0.5}}}}, fh)
    (graphs / "seed1").mkdir()  # its graph lines in seed1/: the names are seed 0's
    (graphs / "seed1" / (os.path.basename(stem1) + ".json")).write_text(
        json.dumps({"mean_reward": 410.0, "success_rate": 0.6, "stderr": 9.0, "episodes": 100, "steps": 41000}))
    entries = sp.paper_code_entries(runs, str(graphs))
    assert [(e["l0"], e["actuator"], e["seed"]) for e in entries] == [
        (1.0, "held", 1), (1.0, "paper's code", 0), (0.7, "held", 0)]
    assert entries[0]["last_graph"]["mean_reward"] == 410.0 and entries[0]["selected"]["graph"] is None
    sel = entries[2]["selected"]
    assert (sel["k"], sel["mean_reward"], sel["last_same_episodes"]) == (20, 61.5, 35.0)
    table = sp.paper_code_table(entries)
    assert ("| true | 0.7 | held | 0 | 300,000 | - | - | 36.0 (0.07) | - | 61.5 (0.00), episode 4,210 (running reward 38.2) "
            "of 20 kept | 55.5 (2.2), 0.00 | 88.79 |") in table
    assert "| true | 1.0 | paper's code | 0 | 60,000 | - | - | 500.0 (1.00) | - | - | - | 500.00 |" in table


def test_the_report_holds_the_paper_code_section_and_the_zero_force_floor(tmp_path):
    """write_report on the committed runs (no sweeps): the JSON gains paper_code and the
    zero-force floor, 0 N every step on the rod, which falls well inside the 500 steps."""
    path = sp.write_report(out=str(tmp_path), sweeps=(), command="cmd")
    saved = json.load(open(path))
    zero = saved["zero_force_rod"]
    assert zero["episodes"] == 20 and zero["success_rate"] == 0.0 and 20 < zero["mean_reward"] < 100
    assert isinstance(saved["paper_code"], list)
    text = (tmp_path / "paper_protocol.md").read_text()
    assert "## The paper's code beside the protocol" in text and f"survives {zero['mean_reward']:.1f}" in text


def test_the_target_takes_each_rod_cells_best_run_and_says_whether_it_was_still_learning(tmp_path):
    """Per rod cell: the best graph figure among seed 0's sweep figure and the runs beside the
    protocol (held actuator only), met at or above the paper within 2 se; a missed cell's reason
    comes from that run's training log (last fifth against the fifth before)."""
    shipped, seeds = str(tmp_path / "policies"), str(tmp_path / "seed{seed}")
    cfg = lambda d: sp.TrainingConfig(**sp.PAPER_RUNG, pole_model="uniform_rod", out_dir=d)  # noqa: E731
    for directory, rewards in ((shipped, [100, 200, 300, 350, 360, 400, 430, 440, 470, 480]),
                               (seeds.format(seed=1), [100, 300, 400, 480, 470, 480, 475, 480, 470, 465])):
        log = policy_stem("true", 1.0, cfg(directory)) + "_episodes.csv"
        os.makedirs(os.path.dirname(log), exist_ok=True)
        for i, r in enumerate(rewards):  # one episode ending in each 10k block
            episode_log.append_episode(log, i + 1, 10_000 * i + 5_000, float(r), 1.0)
    protocol = [{"sensor": "true", "l0": 1.0, "plant": "uniform_rod", "env_steps": 100_000, "mean_reward": 450.0,
                 "stderr": 6.0, "success_rate": 0.5, "paper_mean_reward": 500.0},
                {"sensor": "true", "l0": 1.0, "plant": "point_mass", "env_steps": 1, "mean_reward": 1.0,
                 "stderr": 1.0, "success_rate": 0.0, "paper_mean_reward": 500.0}]  # not a rod cell
    graph = lambda m, se: {"mean_reward": m, "stderr": se, "success_rate": 0.9, "episodes": 100}  # noqa: E731
    paper_code = [{"sensor": "true", "l0": 1.0, "force_duty": 1.0, "seed": 1, "env_steps": 150_000,
                   "last_graph": graph(495.0, 1.5), "selected": {"graph": graph(494.0, 1.0)}},
                  {"sensor": "true", "l0": 1.0, "force_duty": 0.2, "seed": 0, "env_steps": 60_000,
                   "last_graph": graph(499.0, 1.0), "selected": None}]  # another actuator: not the target's
    (e,) = sp.target_entries(protocol, paper_code, shipped, seeds)
    assert (e["seed"], e["policy"], e["mean_reward"], e["met"]) == (1, "last policy", 495.0, False)
    assert e["gap_se"] == pytest.approx(5.0 / 1.5)
    assert e["trend"] == {"blocks": 2, "before": 477.5, "last": 467.5, "rising": False}
    protocol[0]["mean_reward"] = 497.0  # seed 0's own figure now best, within 2 se of 500
    (e,) = sp.target_entries(protocol, paper_code, shipped, seeds)
    assert (e["seed"], e["met"]) == (0, True) and e["trend"]["rising"]
    table = sp.target_table([e])
    assert "| true | 1.0 | 497.0 (6.0), 0.50 | seed 0, last policy, 100,000 env steps | 500.00 | yes |" in table
