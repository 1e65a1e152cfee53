"""SAC training as package parts (cartpole_control/sac/training.py, sac/episode_log.py,
sac_report.py, sac/state_baseline.py): names, the episode log, early stopping, the shared
validation, resume, transfer and metadata. No ROS; tiny budgets (a few hundred env steps)."""
import csv
import json
import math
import os
import types

import numpy as np
import pytest

from cartpole_control.sac import episode_log
from cartpole_control.evaluation.rollout import evaluate
from cartpole_control.sac.policy import DEFAULT_FORCES, POLICY_DIR, SHIPPED_FORCES, SacController
from cartpole_control.sac.training import (EVAL_EPISODES, EVAL_SEED_OFFSET, STOP_AT, Progress, TrainingConfig,
                                           TrainingError, Validation, plot_curve, policy_stem, run_dir,
                                           should_validate, train_cell, transfer_cell)
from cartpole_control.sac.z_features import ORDER
from cartpole_control.sac.z_history_env import ZHistoryEnv
from cartpole_control.synthesis.zero import ZeroController
from cartpole_sim.cells import sac_file
from cartpole_sim.plant.model import CartpoleParams

TINY = dict(steps=200, learning_starts=100, scale_steps=20, checkpoint_every=100, batch_size=16)


def log_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


# --- names ------------------------------------------------------------------------------------

def test_names_are_the_cells_names_with_the_ablation_before_the_plant(tmp_path):
    shipped = TrainingConfig()
    assert shipped.variant() == ""
    assert policy_stem("depth", 0.8, shipped) + ".zip" == os.path.join(POLICY_DIR, sac_file("depth", 0.8))
    rod = TrainingConfig(pole_model="uniform_rod")
    assert policy_stem("true", 0.9, rod) + ".zip" == os.path.join(POLICY_DIR, sac_file("true", 0.9, "uniform_rod"))
    ablation = TrainingConfig(critic="z", actor_input="raw", forces=0, pole_model="uniform_rod", seed=3,
                              out_dir=str(tmp_path / "p"), data_dir=str(tmp_path / "d"))
    assert ablation.variant() == "_critic-z_raw_u0_rod"
    assert policy_stem("true", 0.9, ablation) == str(tmp_path / "p" / "sac_true_l0_0.90_critic-z_raw_u0_rod")
    assert run_dir("true", 0.9, ablation) == str(tmp_path / "d" / "true_l0_0.90_seed3_critic-z_raw_u0_rod")
    paper_actuator = TrainingConfig(critic="z", actor_input="raw", forces=0, pole_model="uniform_rod", force_duty=0.2)
    assert paper_actuator.variant() == "_critic-z_raw_u0_duty0.2_rod"
    assert "--force-duty 0.2" in paper_actuator.flags() and "--force-duty" not in ablation.flags()
    assert paper_actuator.plant().force_duty == 0.2 and ablation.plant() == CartpoleParams(pole_model="uniform_rod")
    assert run_dir("rgb", 1.0, TrainingConfig()).endswith(os.path.join("data", "sac", "rgb_l0_1.00_seed0"))
    windowed = TrainingConfig(feature_window=32)  # its own run, the same policy name
    assert run_dir("rgb", 1.0, windowed).endswith(os.path.join("data", "sac", "rgb_l0_1.00_seed0_w32"))
    assert policy_stem("rgb", 1.0, windowed) == policy_stem("rgb", 1.0, shipped)


def test_a_policy_name_marks_k_against_the_sensors_shipped_recipe_a_run_directory_against_the_default():
    """RGB ships z+u50 (sac.SHIPPED_FORCES): --forces 50 on RGB writes the file the graph loads,
    the default K = 10 a _u10 policy; on true z and depth K = 10 is the shipped name. Run
    directories keep naming K against train_sac.py's default, whatever the sensor."""
    rgb_recipe = TrainingConfig(forces=50, feature_window=32)
    assert SHIPPED_FORCES["rgb"] == 50 and SHIPPED_FORCES["true"] == SHIPPED_FORCES["depth"] == DEFAULT_FORCES
    assert rgb_recipe.variant("rgb") == "" and rgb_recipe.variant("true") == "_u50"
    assert policy_stem("rgb", 0.7, rgb_recipe) + ".zip" == os.path.join(POLICY_DIR, sac_file("rgb", 0.7))
    assert policy_stem("depth", 0.7, rgb_recipe).endswith("sac_depth_l0_0.70_u50")
    assert policy_stem("rgb", 0.7, TrainingConfig()).endswith("sac_rgb_l0_0.70_u10")
    assert policy_stem("true", 0.7, TrainingConfig()) + ".zip" == os.path.join(POLICY_DIR, sac_file("true", 0.7))
    assert run_dir("rgb", 0.7, rgb_recipe).endswith(os.path.join("data", "sac", "rgb_l0_0.70_seed0_u50_w32"))
    assert run_dir("rgb", 0.7, TrainingConfig()).endswith(os.path.join("data", "sac", "rgb_l0_0.70_seed0"))
    assert TrainingConfig(forces=50, pole_model="uniform_rod").variant("rgb") == "_rod"


def test_config_refuses_what_the_script_refuses():
    with pytest.raises(ValueError, match="--forces must be >= 0"):
        TrainingConfig(forces=-1)
    for bad in ({"steps": 0}, {"max_episodes": 0}, {"checkpoint_every": 0}, {"scale_steps": 1}):
        with pytest.raises(ValueError, match="--scale-steps >= 2"):
            TrainingConfig(**bad)
    with pytest.raises(ValueError, match="pole model"):
        TrainingConfig(pole_model="rod")
    with pytest.raises(ValueError, match="critic"):
        TrainingConfig(critic="both")
    for bad in (2, 3, 101, -1):
        with pytest.raises(ValueError, match="--feature-window"):
            TrainingConfig(feature_window=bad)
    with pytest.raises(ValueError, match="--actor-input differences"):
        TrainingConfig(feature_window=32, actor_input="raw")
    ns = types.SimpleNamespace(**{**TrainingConfig().__dict__, "steps": 7, "fixations": [1.0], "transfer_from": None})
    assert TrainingConfig.from_namespace(ns) == TrainingConfig(steps=7)


# --- the episode log --------------------------------------------------------------------------

def test_truncate_log_keeps_the_episodes_that_ended_by_the_checkpoint(tmp_path):
    path = str(tmp_path / "episodes.csv")
    assert episode_log.truncate_log(path, 100) == [] and not os.path.exists(path)
    for ep, (steps, reward) in enumerate([(40, 40.0), (100, 60.0), (130, 30.0), (190, 60.0)], 1):
        episode_log.append_episode(path, ep, steps, reward, 0.05 * ep)
    assert log_rows(path)[0] == {"episode": "1", "env_steps": "40", "reward": "40.0", "wall_s": "0.1"}
    assert episode_log.truncate_log(path, 200) == [40.0, 60.0, 30.0, 60.0]  # nothing after: all kept
    assert episode_log.truncate_log(path, 129) == [40.0, 60.0]
    assert [r["env_steps"] for r in log_rows(path)] == ["40", "100"]
    steps, rewards = episode_log.read_log(path)
    assert steps.tolist() == [40, 100] and rewards.tolist() == [40.0, 60.0]


def test_block_means_and_running_mean():
    steps, rewards = np.array([10, 20, 5001, 12000]), np.array([1.0, 2.0, 4.0, 8.0])
    means = episode_log.block_means(steps, rewards, 15_000, 5000)
    assert means == [1.5, 4.0, 8.0]
    gap = episode_log.block_means(np.array([10, 12000]), np.array([1.0, 3.0]), 15_000, 5000)
    assert gap[0] == 1.0 and math.isnan(gap[1]) and gap[2] == 3.0
    assert episode_log.block_means(steps, np.array([1.0, 1.0, 1.0, 1 / 3]), 15_000, 5000, digits=None)[2] == 1 / 3
    assert episode_log.running_mean(np.arange(3.0), 2).tolist() == [0.5, 1.5]
    assert episode_log.running_mean(np.arange(3.0), 5).tolist() == [0.0, 1.0, 2.0]  # too few: as they are


# --- early stopping ---------------------------------------------------------------------------

def test_should_validate_on_the_mean_of_the_last_20_at_most_once_per_20_episodes():
    assert not should_validate([500.0] * 19, -1, 450)
    assert should_validate([0.0] * 5 + [450.0] * 20, -1, 450)
    assert not should_validate([0.0] + [450.0] * 19, -1, 450)  # mean 427.5
    assert not should_validate([500.0] * 39, 20, 450)  # 19 episodes since the last validation
    assert should_validate([500.0] * 40, 20, 450)


class StubModel:
    """What Progress reads of an SB3 model: the step count; save calls recorded."""

    def __init__(self):
        self.num_timesteps, self.saved = 0, []

    def save(self, path):
        self.saved.append(os.path.basename(path))

    def save_replay_buffer(self, path):
        self.saved.append(os.path.basename(path))


def run_progress(cb, model, rewards):
    """Feed Progress one finished episode per env step; returns the step that stopped it, or None."""
    local = {"infos": [{}], "dones": [True]}
    cb.init_callback(model)
    cb.on_training_start(local, {})
    for reward in rewards:
        model.num_timesteps += 1
        local["infos"][0] = {"steps": reward}
        if not cb.on_step():
            cb.on_training_end()
            return model.num_timesteps
    cb.on_training_end()
    return None


def test_progress_validates_at_the_trigger_and_stops_at_490(tmp_path):
    scores = iter([STOP_AT - 10, STOP_AT + 5])
    calls = []

    def fake_validation(model):
        calls.append(model.num_timesteps)
        return {"mean_reward": next(scores), "success_rate": 0.5}

    model = StubModel()
    cb = Progress(str(tmp_path), 1000, 10_000, 10**9, fake_validation, eval_trigger=450.0)
    stopped = run_progress(cb, model, [460] * 100)
    assert calls == [20, 40]  # at the 20th episode (480: go on), 20 episodes later (495: stop)
    assert stopped == 40
    assert cb.stopped_early == {"at_steps": 40, "episodes": 40,
                                "evaluation": {"mean_reward": STOP_AT + 5, "success_rate": 0.5}}
    assert len(log_rows(cb.csv_path)) == 40
    assert model.saved == ["checkpoint.zip", "replay.pkl"]  # at the end
    assert json.load(open(tmp_path / "progress.json"))["episodes"] == 40


def test_progress_below_the_trigger_never_validates_and_stops_at_max_episodes(tmp_path):
    def no_validation(model):
        raise AssertionError("validated below the trigger")

    cb = Progress(str(tmp_path), 1000, 30, 10**9, no_validation, eval_trigger=450.0)
    assert run_progress(cb, StubModel(), [449] * 100) == 30
    assert cb.stopped_early is None and len(cb.rewards) == 30


# --- the shared validation ---------------------------------------------------------------------

def test_validation_plays_20_episodes_from_seed_plus_10000_continuing_the_stream():
    """One Validation scores every run and transfer: its first call the first 20 episodes of
    seed + 10,000, a second call on the same object the next 20."""
    env = ZHistoryEnv("true", 1.0)
    env.sim.seed(3 + EVAL_SEED_OFFSET)
    first_40 = evaluate(env.sim, ZeroController(), env.estimator, 2 * EVAL_EPISODES)["rewards"]
    env.close()
    with Validation("true", 1.0, seed=3) as validation:
        first, second = validation(ZeroController()), validation(ZeroController())
    assert first["episodes"] == second["episodes"] == EVAL_EPISODES and "rewards" not in first
    assert first["mean_reward"] == pytest.approx(np.mean(first_40[:EVAL_EPISODES]))
    assert second["mean_reward"] == pytest.approx(np.mean(first_40[EVAL_EPISODES:]))
    assert first["mean_reward"] != second["mean_reward"]


# --- training, resume, metadata, transfer (tiny budgets) ---------------------------------------

@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A 200-step run of the true-z l0 = 1.0 cell, then the same run given 300 steps after a
    'killed' run's episodes beyond the 200-step checkpoint were appended to its log."""
    import torch

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("sac")
    config = TrainingConfig(**TINY, out_dir=str(root / "policies"), data_dir=str(root / "data"), snapshot_every=100)
    first = train_cell("true", 1.0, config, "first")
    log = os.path.join(run_dir("true", 1.0, config), "episodes.csv")
    before = log_rows(log)
    n = len(before)
    for k in (1, 2):  # logged after the last checkpoint by a run that was then killed
        episode_log.append_episode(log, n + k, 200 + 20 * k, 999.0, 1e6)
    second = train_cell("true", 1.0, TrainingConfig(**{**TINY, "steps": 300}, out_dir=config.out_dir,
                                                    data_dir=config.data_dir, snapshot_every=100), "second")
    return types.SimpleNamespace(config=config, first=first, second=second, before=before, log=log)


def test_resume_truncates_the_log_to_the_checkpoint_and_continues(tiny_run):
    after = log_rows(tiny_run.log)
    assert after[:len(tiny_run.before)] == tiny_run.before
    assert "999.0" not in {r["reward"] for r in after}  # the killed run's episodes are gone
    assert [int(r["episode"]) for r in after] == list(range(1, len(after) + 1))
    steps = [int(r["env_steps"]) for r in after]
    assert steps == sorted(steps) and steps[-1] <= 300 and steps[len(tiny_run.before)] > 200
    assert tiny_run.first["env_steps"] == 200 and tiny_run.second["env_steps"] == 300
    assert tiny_run.second["episodes"] == len(after)
    assert tiny_run.second["wall_s"] > tiny_run.first["wall_s"]  # the resumed run's time included


def test_snapshots_are_kept_across_the_resume_and_shipped_with_their_index(tiny_run):
    """snapshot_every = 100: the first run's snapshots at 100 and 200 env steps survive its
    resume, the second adds 300; all three ship in <policy>_snapshots/ with index.json, each a
    policy the controller node can load, the last one the trained model's (one update before)."""
    stem = policy_stem("true", 1.0, tiny_run.config)
    index = json.load(open(os.path.join(stem + "_snapshots", "index.json")))
    assert [s["env_steps"] for s in index["snapshots"]] == [100, 200, 300]
    assert (index["sensor"], index["fixation"], index["command"], index["seed"]) == ("true", 1.0, "second", 0)
    policies = [SacController.load(os.path.join(stem + "_snapshots", s["file"])) for s in index["snapshots"]]
    weights = [np.concatenate([w.detach().numpy().ravel() for w in p.model.actor.parameters()]) for p in policies]
    assert all(not np.array_equal(a, b) for a, b in ((weights[0], weights[1]), (weights[1], weights[2])))
    assert TrainingConfig(snapshot_every=100).variant() == TrainingConfig().variant()
    with pytest.raises(ValueError, match="snapshot-every"):
        TrainingConfig(snapshot_every=-1)


def test_the_shipped_files_and_metadata(tiny_run):
    stem = policy_stem("true", 1.0, tiny_run.config)
    for ext in (".zip", ".png", "_episodes.csv"):
        assert os.path.getsize(stem + ext) > 0, ext
    assert log_rows(stem + "_episodes.csv") == log_rows(tiny_run.log)
    meta = json.load(open(stem + ".json"))
    assert meta["command"] == "second" and meta["sensor"] == "true" and meta["fixation"] == 1.0
    assert meta["pole_model"] == "point_mass" and meta["seed"] == 0 and meta["observation"] == "z+u10"
    assert meta["budget"] == {"env_steps": 300, "max_episodes": 10_000}
    assert meta["early_stopping"] == {"eval_trigger": 450.0, "stop_at": 490, "eval_episodes": 20}
    assert meta["env_steps"] == 300 and meta["episodes"] == tiny_run.second["episodes"]
    assert meta["stopped_early"] is None
    assert meta["evaluation"]["episodes"] == 20
    assert meta["evaluation"]["mean_reward"] == tiny_run.second["mean_reward"]
    assert meta["hyperparameters"] == {"alpha": 0.2, "tau": 0.005, "gamma": 0.99, "lr": 3e-4,
                                       "net_arch": [256, 256], "batch_size": 16, "history": 200, "forces": 10}
    assert len(meta["networks"]["feature_scales_m"]) == ORDER + 1 and meta["networks"]["scale_steps"] == 20
    assert "beside the last 10 forces" in meta["networks"]["actor"]
    assert meta["networks"]["critics"].startswith("sim state")
    assert os.path.normpath(meta["training_log"]).endswith(os.path.join("true_l0_1.00_seed0", "episodes.csv"))
    # the score shipped is the shared Validation's first call on the shipped policy
    with Validation("true", 1.0, seed=0) as validation:
        again = validation(SacController.load(stem + ".zip"))
    assert again == meta["evaluation"]


def test_a_checkpoint_of_other_networks_is_refused_with_fresh(tmp_path):
    from stable_baselines3 import SAC

    from cartpole_sim.plant.env import CartpoleEnv

    config = TrainingConfig(**TINY, out_dir=str(tmp_path / "p"), data_dir=str(tmp_path / "d"))
    os.makedirs(run_dir("true", 1.0, config))
    env = CartpoleEnv("state", 1.0)
    SAC("MlpPolicy", env, buffer_size=10, learning_starts=10, device="cpu").save(
        os.path.join(run_dir("true", 1.0, config), "checkpoint.zip"))
    env.close()
    with pytest.raises(TrainingError, match="does not fit the current networks.*rerun with --fresh"):
        train_cell("true", 1.0, config, "x")
    assert not os.path.exists(tmp_path / "p")


def test_transfer_refuses_a_missing_source_with_the_command_to_make_it(tmp_path):
    config = TrainingConfig(forces=0, pole_model="uniform_rod", out_dir=str(tmp_path))
    with pytest.raises(TrainingError) as e:
        transfer_cell("depth", 0.9, "true", config, "x")
    assert str(e.value) == (f"--transfer-from true: no policy at {tmp_path}/sac_true_l0_0.90_u0_rod.zip; train it "
                            f"with python scripts/train_sac.py --fixations 0.9 --sensors true --forces 0 "
                            f"--pole-model uniform_rod --out-dir {tmp_path}")
    assert os.listdir(tmp_path) == []
    shipped_names = TrainingConfig(data_dir=str(tmp_path))  # no cell of l0 = 0.55 is shipped
    with pytest.raises(TrainingError) as e:
        transfer_cell("depth", 0.55, "true", shipped_names, "x")
    assert str(e.value) == (f"--transfer-from true: no policy at {POLICY_DIR}/sac_true_l0_0.55.zip; train it with "
                            "python scripts/train_sac.py --fixations 0.55 --sensors true")


def test_transfer_ships_the_source_policy_scored_by_this_cells_validation(tiny_run):
    out = transfer_cell("depth", 1.0, "true", tiny_run.config, "transfer")
    src, dst = policy_stem("true", 1.0, tiny_run.config), policy_stem("depth", 1.0, tiny_run.config)
    for ext in (".zip", ".png", "_episodes.csv"):
        assert open(src + ext, "rb").read() == open(dst + ext, "rb").read(), ext
    meta, src_meta = json.load(open(dst + ".json")), json.load(open(src + ".json"))
    assert meta["sensor"] == "depth" and meta["command"] == "transfer"
    assert meta["trained_on"]["sensor"] == "true" and meta["trained_on"]["command"] == src_meta["command"]
    assert meta["trained_on"]["evaluation"] == src_meta["evaluation"]
    assert meta["env_steps"] == src_meta["env_steps"] and meta["hyperparameters"] == src_meta["hyperparameters"]
    with Validation("depth", 1.0, seed=0) as validation:
        assert validation(SacController.load(src + ".zip")) == meta["evaluation"]
    assert out == {"fixation": 1.0, "sensor": "depth", "trained_on": "true", "env_steps": 300,
                   "mean_reward": meta["evaluation"]["mean_reward"],
                   "success_rate": meta["evaluation"]["success_rate"]}


def test_plot_curve_draws_a_log_and_skips_an_empty_one(tmp_path):
    path = str(tmp_path / "episodes.csv")
    episode_log.write_log(path, [])
    plot_curve(path, str(tmp_path / "empty.png"), "t")
    assert not os.path.exists(tmp_path / "empty.png")
    episode_log.write_log(path, [(k, 30 * k, 20 + k, 0.1 * k) for k in range(1, 31)])
    plot_curve(path, str(tmp_path / "curve.png"), "t")
    assert os.path.getsize(tmp_path / "curve.png") > 5000


# --- the report and the state baseline ---------------------------------------------------------

def write_policy_meta(directory, name, sensor, fixation, command, env_steps=10_000, stopped=None, actor="orders 0-3"):
    os.makedirs(directory, exist_ok=True)
    meta = {"sensor": sensor, "fixation": fixation, "env_steps": env_steps, "episodes": 3, "wall_s": 12.34,
            "budget": {"env_steps": 20_000}, "stopped_early": stopped, "command": command,
            "evaluation": {"mean_reward": 321.0, "success_rate": 0.25}, "observation": "z+u10",
            "networks": {"actor": actor, "critics": "sim state ..."}}
    with open(os.path.join(directory, name + ".json"), "w") as f:
        json.dump(meta, f)
    episode_log.write_log(os.path.join(directory, name + "_episodes.csv"),
                          [(1, 2000, 10.0, 1.0), (2, 4000, 30.0, 2.0), (3, 9000, 50.0, 3.0)])


def test_sac_report_tables_the_policies_and_the_distinct_runs(tmp_path):
    from cartpole_control.studies.sac_report import MissingPolicies, write_report

    with pytest.raises(MissingPolicies, match="train with scripts/train_sac.py"):
        write_report(str(tmp_path / "out"), str(tmp_path / "none"), str(tmp_path / "none"))
    pol, abl = str(tmp_path / "pol"), str(tmp_path / "abl")
    write_policy_meta(pol, "sac_true_l0_0.90", "true", 0.9, "cmd a", stopped={"at_steps": 9000})
    write_policy_meta(pol, "sac_depth_l0_1.00", "depth", 1.0, "cmd b")
    # beside the shipped ones: the paper's protocol and a run's selected policy, not tabled here
    write_policy_meta(pol, "sac_true_l0_0.90_critic-z_raw_u0_rod", "true", 0.9, "cmd p")
    write_policy_meta(pol, "sac_true_l0_0.90_critic-z_raw_u0_rod_best5", "true", 0.9, "cmd p")
    write_policy_meta(abl, "sac_true_l0_0.90_u10", "true", 0.9, "cmd a", stopped={"at_steps": 9000})  # = shipped
    write_policy_meta(abl, "sac_true_l0_0.90_raw", "true", 0.9, "cmd c", actor="orders 0-0")
    lines, rows = write_report(str(tmp_path / "out"), pol, abl)
    assert [r["name"] for r in rows] == ["sac_true_l0_0.90", "sac_depth_l0_1.00", "sac_true_l0_0.90_raw",
                                         "sac_true_l0_0.90_u10"]
    assert rows[0]["blocks"] == [20.0, 50.0] and rows[0]["paper"] == (500.0, 1.0)
    assert "| true | 0.9 | point mass | 10,000 (20,000) | 12 | 9000 | 321.0 | 0.25 | 500.0 / 1.0 |" in lines
    runs = [line.split(" | ")[0] for line in lines if line.startswith("| sac_")]
    assert runs == ["| sac_true_l0_0.90", "| sac_true_l0_0.90_raw"]  # the _u10 copy of the shipped run once
    assert any("raw history / its spread" in line for line in lines)
    assert open(tmp_path / "out" / "sac.md").read() == "\n".join(lines) + "\n"
    assert os.path.getsize(tmp_path / "out" / "curves.png") > 5000


def test_state_baseline_curve_and_budget():
    from cartpole_control.sac.state_baseline import check_budget, training_curve

    curve = training_curve(np.array([100, 4000, 12_000]), np.array([10.0, 20.0, 40.0]), 15_000)
    assert curve == {"0": 15.0, "10000": 40.0}  # no episode ended in (5000, 10000]
    with pytest.raises(ValueError, match="--steps >= 1000"):
        check_budget(999, 20)
    with pytest.raises(ValueError, match="--eval-episodes >= 1"):
        check_budget(1000, 0)
    check_budget(1000, 1)
