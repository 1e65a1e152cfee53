"""The paper's model selection (cartpole_control/sac/best_checkpoints.py, training.select):
the top checkpoints by running reward, kept across a resume, and the best of them chosen by
one set of validation episodes. No SB3: the model's save is a stand-in that writes a file."""
import json
import os

import pytest

from cartpole_control.sac.best_checkpoints import BestCheckpoints, running_reward
from cartpole_control.sac.training import TrainingConfig, select


def writer(path):
    with open(path, "w") as f:
        f.write("model")


def test_running_reward_is_the_mean_of_the_last_100():
    assert running_reward([1.0, 3.0]) == 2.0
    assert running_reward([0.0] * 50 + [2.0] * 100) == 2.0


def test_every_tenth_episode_is_offered_and_the_top_k_are_kept(tmp_path):
    best = BestCheckpoints(str(tmp_path / "best"), keep=2)
    rewards, saved = [], []
    for reward in [10] * 10 + [50] * 10 + [20] * 10 + [90] * 10 + [30] * 5:
        rewards.append(float(reward))
        if best.offer(rewards, 7 * len(rewards), writer):
            saved.append(len(rewards))
    # running rewards 10, 30, 26.7, 42.5 at episodes 10-40: 30 evicts 10 (the worst kept), 40 evicts 30
    assert saved == [10, 20, 30, 40]
    kept = best.candidates()
    assert [c["episode"] for c in kept] == [40, 20]
    assert kept[0]["running_reward"] == pytest.approx((100 + 500 + 200 + 900) / 40)
    assert kept[0]["env_steps"] == 280
    assert sorted(os.listdir(tmp_path / "best")) == ["episode_20.zip", "episode_40.zip", "index.json"]


def test_a_resumed_run_keeps_what_its_checkpoint_had_and_drops_what_came_after(tmp_path):
    d = str(tmp_path / "best")
    best = BestCheckpoints(d, keep=3)
    rewards = []
    for reward in [10] * 10 + [20] * 10 + [30] * 10:
        rewards.append(float(reward))
        best.offer(rewards, len(rewards), writer)
    resumed = BestCheckpoints(d, keep=3, resumed_episodes=25)  # the model checkpoint had 25 episodes
    assert [c["episode"] for c in resumed.candidates()] == [20, 10]
    assert not os.path.exists(os.path.join(d, "episode_30.zip"))
    assert [e["episode"] for e in json.load(open(os.path.join(d, "index.json")))] == [10, 20]
    with pytest.raises(ValueError, match="keep"):
        BestCheckpoints(d, keep=0)


def test_select_scores_every_candidate_and_the_final_and_ships_the_highest():
    candidates = [{"episode": 40, "env_steps": 400, "running_reward": 80.0, "path": "a.zip"},
                  {"episode": 20, "env_steps": 200, "running_reward": 60.0, "path": "b.zip"}]
    scores = {"a.zip": 70.0, "b.zip": 95.0, "final-model": 90.0}
    sel = select(candidates, {"env_steps": 500}, lambda p: {"mean_reward": scores[p]}, "final-model")
    assert sel["chosen"]["episode"] == 20 and sel["chosen"]["evaluation"]["mean_reward"] == 95.0
    assert [c["evaluation"]["mean_reward"] for c in sel["candidates"]] == [70.0, 95.0]
    assert sel["final"] == {"episode": "final", "env_steps": 500, "evaluation": {"mean_reward": 90.0}}
    scores["final-model"] = 99.0
    assert select(candidates, {"env_steps": 500}, lambda p: {"mean_reward": scores[p]},
                  "final-model")["chosen"]["episode"] == "final"


def test_select_best_leaves_the_run_and_its_names_alone():
    assert TrainingConfig(select_best=20).variant() == TrainingConfig().variant()
    with pytest.raises(ValueError, match="select-best"):
        TrainingConfig(select_best=-1)


def test_a_tiny_run_with_select_best_ships_the_chosen_beside_the_last(tmp_path):
    """400 env steps (over 10 episodes of a barely trained policy): the run keeps its top 2
    checkpoints under data/<run>/best, scores them and its last policy on the same validation
    episodes, and ships the chosen as <policy>_best2 (.zip, .json with the selection)."""
    import torch

    from cartpole_control.sac.training import policy_stem, run_dir, train_cell

    torch.set_num_threads(1)
    config = TrainingConfig(steps=400, learning_starts=100, scale_steps=20, checkpoint_every=100, batch_size=16,
                            select_best=2, out_dir=str(tmp_path / "p"), data_dir=str(tmp_path / "d"))
    train_cell("true", 1.0, config, "cmd")
    stem = policy_stem("true", 1.0, config)
    meta = json.load(open(stem + "_best2.json"))
    sel = meta["selection"]
    assert 1 <= len(sel["candidates"]) <= 2 and os.path.exists(stem + "_best2.zip") and os.path.exists(stem + ".zip")
    scores = [c["evaluation"]["mean_reward"] for c in sel["candidates"]] + [sel["final"]["evaluation"]["mean_reward"]]
    assert meta["evaluation"]["mean_reward"] == max(scores) == sel["chosen"]["evaluation"]["mean_reward"]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for c in sel["candidates"]:  # recorded relative to the repository, each a kept checkpoint
        assert os.path.samefile(os.path.dirname(os.path.join(root, c["path"])), os.path.join(run_dir("true", 1.0, config), "best"))
        assert os.path.exists(os.path.join(root, c["path"]))
