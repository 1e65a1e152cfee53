#!/usr/bin/env python3
"""Train SAC policies on the perceived z history (paper Sec. 3.2, Appendix F), one cell or many.

A cell is a fixation l0 and a sensor (true | depth | rgb). The env (cartpole_control/
z_history_env.py) runs the project's sim and the shipped perception model for that cell, so the
policy trains on what the graph deploys. Appendix F: alpha = 0.2 (0.01 for RGB), tau = 0.005,
gamma = 0.99, lr = 3e-4, Adam, actor and critics 256-256 ReLU; reward 1 per step survived,
episodes of at most 500 steps; up to --max-episodes (paper: 10,000) and --steps env steps.
Two departures, both in cartpole_control/sac_networks.py: the actor reads the z history in a
standardized backward-difference basis (z_features.py: an invertible linear map, scales taken
on --scale-steps steps of random forces through the cell's perception), and the critics read
the sim's true state (asymmetric actor-critic; the deployed actor sees only z).

Early stopping: whenever the last 20 training episodes average >= --eval-trigger (450; at most
once per 20 episodes), the policy is evaluated deterministically on 20 episodes; at >= 490
training stops. (The stochastic training policy on a CNN's estimates rarely strings 20 full
episodes together although the deterministic one balances; the trigger was 495 before.) Runs resume: every
--checkpoint-every steps the model and replay buffer go to DATA/<cell>/ with the episode log
(episodes.csv: episode, env_steps, reward, wall_s); a rerun continues from there. The policy
ships to cartpole_control/policies/sac_<sensor>_l0_<l0>.zip with .json metadata (command,
seed, budget, steps and wall time used, evaluation) and a .png learning curve.

--transfer-from true ships the true-z policy of the same l0 for an image cell, evaluated with
that cell's CNN (no training): the policies trained on true z take the depth CNN's 0.3 mm error
(README, SAC).

Long runs belong in the background:
  nohup python scripts/train_sac.py --fixations 1.0 --sensors true > logs/sac.log 2>&1 &

Examples:
  python scripts/train_sac.py --fixations 1.0 --sensors true --steps 100000
  python scripts/train_sac.py --fixations 1.0 0.9 --sensors true depth --steps 300000 --seed 1
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cartpole_control.sac import DEFAULT_FORCES, SacController, observation_name, policy_path  # noqa: E402
from cartpole_control.sac_networks import ALPHA, APPENDIX_F, NET_ARCH, make_sac  # noqa: E402
from cartpole_control.rollout import evaluate  # noqa: E402
from cartpole_control.z_features import ORDER, feature_scales  # noqa: E402
from cartpole_control.z_history_env import WithState, ZHistoryEnv, random_force_histories  # noqa: E402
from cartpole_sim.model import POLE_MODELS, CartpoleParams  # noqa: E402


class Progress(BaseCallback):
    """Episode log (CSV), progress bar, checkpoints, early stopping."""

    def __init__(self, cell_dir, total, max_episodes, checkpoint_every, evaluate_fn, resumed_at=0,
                 eval_trigger=450.0):
        super().__init__()
        self.eval_trigger = eval_trigger
        self.cell_dir, self.total, self.max_episodes = cell_dir, total, max_episodes
        self.checkpoint_every, self.evaluate_fn = checkpoint_every, evaluate_fn
        self.csv_path = os.path.join(cell_dir, "episodes.csv")
        self.rewards = []
        if os.path.exists(self.csv_path):
            with open(self.csv_path) as f:
                rows = list(csv.DictReader(f))
            # episodes a killed run logged after its last checkpoint are not in the resumed model
            kept = [r for r in rows if int(r["env_steps"]) <= resumed_at]
            if len(kept) < len(rows):
                with open(self.csv_path, "w", newline="") as f:
                    w = csv.DictWriter(f, fieldnames=["episode", "env_steps", "reward", "wall_s"])
                    w.writeheader()
                    w.writerows(kept)
            self.rewards = [float(r["reward"]) for r in kept]
        self.t0 = time.monotonic()
        meta = os.path.join(cell_dir, "progress.json")  # the wall time of the runs this one resumes
        self.wall_before = json.load(open(meta)).get("wall_s", 0.0) if resumed_at and os.path.exists(meta) else 0.0
        self.bar = None
        self.stopped_early = None
        self.last_eval_at = -1

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, unit="step", desc="sac")

    def wall(self) -> float:
        return self.wall_before + time.monotonic() - self.t0

    def _on_step(self) -> bool:
        self.bar.update(1)
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self.rewards.append(float(info.get("steps", 0)))
                new = not os.path.exists(self.csv_path)
                with open(self.csv_path, "a", newline="") as f:
                    w = csv.writer(f)
                    if new:
                        w.writerow(["episode", "env_steps", "reward", "wall_s"])
                    w.writerow([len(self.rewards), self.model.num_timesteps, self.rewards[-1], f"{self.wall():.1f}"])
                recent = self.rewards[-20:]
                self.bar.set_postfix(episodes=len(self.rewards), recent=f"{np.mean(recent):.0f}")
                if len(recent) == 20 and np.mean(recent) >= self.eval_trigger and \
                        len(self.rewards) - self.last_eval_at >= 20:
                    self.last_eval_at = len(self.rewards)
                    ev = self.evaluate_fn(self.model)
                    tqdm.write(f"evaluation at {self.model.num_timesteps} steps: mean reward {ev['mean_reward']:.1f}, "
                               f"success {ev['success_rate']:.2f}", file=sys.stderr)
                    if ev["mean_reward"] >= 490:
                        self.stopped_early = {"at_steps": self.model.num_timesteps, "episodes": len(self.rewards),
                                              "evaluation": ev}
                        return False
        if self.model.num_timesteps % self.checkpoint_every == 0:
            self.checkpoint()
        return len(self.rewards) < self.max_episodes

    def checkpoint(self) -> None:
        self.model.save(os.path.join(self.cell_dir, "checkpoint.zip"))
        self.model.save_replay_buffer(os.path.join(self.cell_dir, "replay.pkl"))
        with open(os.path.join(self.cell_dir, "progress.json"), "w") as f:
            json.dump({"env_steps": self.model.num_timesteps, "episodes": len(self.rewards), "wall_s": self.wall()}, f)

    def _on_training_end(self) -> None:
        self.checkpoint()
        self.bar.close()


def plot_curve(csv_path: str, png: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    steps = np.array([float(r["env_steps"]) for r in rows])
    rew = np.array([float(r["reward"]) for r in rows])
    run = np.convolve(rew, np.ones(20) / 20, mode="valid") if len(rew) >= 20 else rew
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    axes[0].plot(np.arange(1, len(rew) + 1), rew, alpha=0.3)
    axes[0].plot(np.arange(len(rew) - len(run) + 1, len(rew) + 1), run)
    axes[0].set_xlabel("episode")
    axes[1].plot(steps, rew, alpha=0.3)
    axes[1].plot(steps[len(steps) - len(run):], run)
    axes[1].set_xlabel("env steps")
    for ax in axes:
        ax.set_ylabel("episode reward")
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def variant(a) -> str:
    """'' for the shipped networks, else what the ablation changes (names its data and policy)."""
    parts = ([] if a.critic == "state" else ["critic-z"]) + ([] if a.actor_input == "differences" else ["raw"])
    parts += [f"u{a.forces}"] if a.forces != DEFAULT_FORCES else []
    parts += [] if a.pole_model == "point_mass" else ["rod"]
    return "".join("_" + p for p in parts)


def train_cell(sensor, l0, a, command) -> dict:
    cell_dir = os.path.join(a.data_dir, f"{sensor}_l0_{l0:.2f}_seed{a.seed}{variant(a)}")
    os.makedirs(cell_dir, exist_ok=True)
    z_env = ZHistoryEnv(sensor, l0, params=CartpoleParams(pole_model=a.pole_model), forces=a.forces)
    env = WithState(z_env)
    ckpt = os.path.join(cell_dir, "checkpoint.zip")
    if os.path.exists(ckpt) and not a.fresh:
        try:
            model = SAC.load(ckpt, env=env, device="cpu")
        except ValueError as e:  # a checkpoint of the raw-MLP networks this script trained before
            raise SystemExit(f"{ckpt} does not fit the current networks ({e}); rerun with --fresh") from e
        model.load_replay_buffer(os.path.join(cell_dir, "replay.pkl"))
        print(f"resuming {cell_dir} at {model.num_timesteps} steps", file=sys.stderr)
    else:
        for old in ("checkpoint.zip", "replay.pkl", "progress.json", "episodes.csv"):
            if os.path.exists(os.path.join(cell_dir, old)):
                os.remove(os.path.join(cell_dir, old))
        order = ORDER if a.actor_input == "differences" else 0
        scales = feature_scales(random_force_histories(z_env, a.scale_steps, a.seed + 20_000), order)
        env.reset(seed=a.seed)
        model = make_sac(env, sensor, scales, a.seed, a.batch_size, min(a.steps, 1_000_000), a.learning_starts,
                         a.critic)
    scales = model.policy_kwargs["features_extractor_kwargs"]["scales"]
    eval_env = ZHistoryEnv(sensor, l0, params=CartpoleParams(pole_model=a.pole_model), estimator=z_env.estimator)
    eval_env.sim.seed(a.seed + 10_000)

    def eval_fn(m):
        ctrl = SacController(m)
        return {k: v for k, v in evaluate(eval_env.sim, ctrl, eval_env.estimator, 20).items() if k != "rewards"}

    cb = Progress(cell_dir, a.steps, a.max_episodes, a.checkpoint_every, eval_fn, model.num_timesteps,
                  a.eval_trigger)
    remaining = a.steps - model.num_timesteps
    if remaining > 0 and len(cb.rewards) < a.max_episodes:
        model.learn(total_timesteps=remaining, callback=cb, reset_num_timesteps=False)
    final = cb.stopped_early["evaluation"] if cb.stopped_early else eval_fn(model)
    out = os.path.join(a.out_dir, os.path.basename(policy_path(sensor, l0)).replace(".zip", variant(a) + ".zip"))
    os.makedirs(os.path.dirname(out), exist_ok=True)
    model.save(out)
    plot_curve(cb.csv_path, os.path.splitext(out)[0] + ".png", f"SAC {sensor}, l0 = {l0}")
    meta = {"sensor": sensor, "fixation": l0, "pole_model": a.pole_model, "seed": a.seed, "command": command,
            "observation": observation_name(a.forces),
            "budget": {"env_steps": a.steps, "max_episodes": a.max_episodes},
            "early_stopping": {"eval_trigger": a.eval_trigger, "stop_at": 490, "eval_episodes": 20},
            "paper_budget": {"max_episodes": 10000, "steps_to_converge": "over 500k (Fig. 5)"},
            "env_steps": int(model.num_timesteps), "episodes": len(cb.rewards), "wall_s": cb.wall(),
            "stopped_early": cb.stopped_early, "evaluation": final,
            "hyperparameters": {"alpha": ALPHA[sensor], "tau": APPENDIX_F["tau"], "gamma": APPENDIX_F["gamma"],
                                "lr": APPENDIX_F["learning_rate"],
                                "net_arch": list(NET_ARCH), "batch_size": a.batch_size,
                                "history": z_env.history.buf.shape[0], "forces": a.forces},
            "networks": {"actor": f"z history -> z_features.DifferenceFeatures (orders 0-{len(scales) - 1})"
                                  + (f", beside the last {a.forces} forces / limit" if a.forces else "")
                                  + " -> 256-256 ReLU",
                         "critics": ("sim state (h, h', theta, theta') -> 256-256 ReLU (training only)"
                                     if a.critic == "state" else
                                     "the actor's input layer on the z history -> 256-256 ReLU"),
                         "feature_scales_m": scales, "scale_steps": a.scale_steps},
            "machine": f"{platform.machine()}, {os.cpu_count()} cpus, torch {torch.__version__}",
            "training_log": os.path.relpath(cb.csv_path, ROOT)}
    with open(os.path.splitext(out)[0] + ".json", "w") as f:
        json.dump(meta, f, indent=1)
    import shutil

    shutil.copy(cb.csv_path, os.path.splitext(out)[0] + "_episodes.csv")
    env.close()
    eval_env.close()
    return {"fixation": l0, "sensor": sensor, "env_steps": meta["env_steps"], "episodes": meta["episodes"],
            "wall_s": meta["wall_s"], "mean_reward": final["mean_reward"], "success_rate": final["success_rate"]}


def transfer_cell(sensor, l0, a, command) -> dict:
    """--transfer-from SOURCE: the SOURCE sensor's policy of this l0, evaluated with this cell's
    perception (the same 20 episodes as every evaluation here) and shipped as this cell's, with
    metadata saying what it was trained on. No training."""
    name = os.path.basename(policy_path(sensor, l0)).replace(".zip", variant(a))
    src = os.path.join(a.out_dir, os.path.basename(policy_path(a.transfer_from, l0)).replace(".zip", variant(a) + ".zip"))
    if not os.path.exists(src):
        raise SystemExit(f"--transfer-from {a.transfer_from}: no policy at {src}; train it with "
                         f"python scripts/train_sac.py --fixations {l0:g} --sensors {a.transfer_from}")
    src_meta = json.load(open(os.path.splitext(src)[0] + ".json"))
    eval_env = ZHistoryEnv(sensor, l0, params=CartpoleParams(pole_model=a.pole_model))
    eval_env.sim.seed(a.seed + 10_000)
    try:
        ctrl = SacController.load(src, observation=observation_name(a.forces))
        ev = {k: v for k, v in evaluate(eval_env.sim, ctrl, eval_env.estimator, 20).items() if k != "rewards"}
    finally:
        eval_env.close()
    import shutil

    out = os.path.join(a.out_dir, name)
    for ext in (".zip", ".png", "_episodes.csv"):
        shutil.copy(os.path.splitext(src)[0] + ext, out + ext)
    meta = {**src_meta, "sensor": sensor, "command": command, "evaluation": ev,
            "trained_on": {"sensor": a.transfer_from, "policy": os.path.relpath(src, ROOT),
                           "command": src_meta["command"], "evaluation": src_meta["evaluation"]}}
    with open(out + ".json", "w") as f:
        json.dump(meta, f, indent=1)
    print(f"{sensor} l0={l0}: the {a.transfer_from} policy scores {ev['mean_reward']:.1f} "
          f"(success {ev['success_rate']:.2f}) with this perception -> {os.path.relpath(out, ROOT)}.zip", file=sys.stderr)
    return {"fixation": l0, "sensor": sensor, "trained_on": a.transfer_from, "env_steps": meta["env_steps"],
            "mean_reward": ev["mean_reward"], "success_rate": ev["success_rate"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fixations", type=float, nargs="+", default=[1.0])
    ap.add_argument("--sensors", nargs="+", choices=("true", "depth", "rgb"), default=["true"])
    ap.add_argument("--steps", type=int, default=200_000, help="env-step budget per cell")
    ap.add_argument("--max-episodes", type=int, default=10_000, help="paper: 10,000")
    ap.add_argument("--learning-starts", type=int, default=1000)
    ap.add_argument("--batch-size", type=int, default=256,
                    help="SAC minibatch (not in Appendix F; SB3's default 256; each update costs "
                         "about batch x 0.35 MFLOP, so 64 trains ~3x faster on a CPU)")
    ap.add_argument("--checkpoint-every", type=int, default=10_000)
    ap.add_argument("--scale-steps", type=int, default=4000,
                    help="steps of random forces whose histories set the actor's feature scales")
    ap.add_argument("--eval-trigger", type=float, default=450.0,
                    help="mean of the last 20 training rewards at which the deterministic policy is evaluated "
                         "(20 episodes; training stops at >= 490)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint")
    ap.add_argument("--critic", choices=("state", "z"), default="state",
                    help="what the critics read: the sim's state (shipped) or the z history (Appendix F; ablation)")
    ap.add_argument("--actor-input", choices=("differences", "raw"), default="differences",
                    help="the actor's input layer: the difference basis (shipped) or the raw history "
                         "divided by its spread (ablation)")
    ap.add_argument("--forces", type=int, default=DEFAULT_FORCES,
                    help="K: the actor also reads the last K forces it sent (0: the z history alone, "
                         "Appendix F); a policy's .json names its observation ('z' or 'z+uK')")
    ap.add_argument("--transfer-from", choices=("true", "depth", "rgb"),
                    help="train nothing: ship that sensor's policy of the same l0 as this cell's, after "
                         "evaluating it with this cell's perception (the .json records both)")
    ap.add_argument("--pole-model", choices=POLE_MODELS, default="point_mass",
                    help="the simulated pole: point_mass (the paper's theory, default) or uniform_rod "
                         "(what the paper's code simulated); a rod policy's name ends in _rod")
    ap.add_argument("--out-dir", default=os.path.dirname(policy_path("true", 1.0)),
                    help="where the policy, its metadata, log and curve go (default: the shipped ones); "
                         "an ablation's names end in _critic-z, _raw, _uK and/or _rod")
    ap.add_argument("--data-dir", default=os.path.join(ROOT, "data", "sac"))
    a = ap.parse_args(argv)
    if a.forces < 0:
        ap.error("--forces must be >= 0")
    if a.steps < 1 or a.max_episodes < 1 or a.checkpoint_every < 1 or a.scale_steps < 2:
        ap.error("--steps, --max-episodes and --checkpoint-every must be >= 1, --scale-steps >= 2")
    if any(not 0 < f <= 1.0 for f in a.fixations):
        ap.error("fixations must be in (0, 1]")
    torch.set_num_threads(1)
    command = " ".join(["python", "scripts/train_sac.py"] + (argv if argv is not None else sys.argv[1:]))
    cell = transfer_cell if a.transfer_from else train_cell
    results = [cell(s, f, a, command) for f in a.fixations for s in a.sensors if s != a.transfer_from]
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
