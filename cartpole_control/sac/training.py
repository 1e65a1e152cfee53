"""SAC training of one cell (paper Sec. 3.2, Appendix F): resumable runs, early stopping, shipping.

A cell is a sensor (true | depth | rgb) and a fixation l0 [m] on a pole model (cartpole_sim/
cells.py). ``train_cell`` trains stable-baselines3's SAC (sac/networks.py's make_sac: the actor on
the z history, the critics on the sim's state) on the cell's z_history_env.WithState env:

- Resumable: every ``checkpoint_every`` env steps the model, its replay buffer and
  progress.json (env steps, episodes, wall time [s]) go to the run's data directory
  (``data_dir/<sensor>_l0_<l0>_seed<seed><variant>/``) beside the episode log
  (sac/episode_log.py); a rerun continues from the checkpoint, the episodes a killed run logged
  after it dropped from the log.
- Early stopping (``Progress``): whenever the last 20 training episodes average at least
  ``eval_trigger`` (at most once per 20 episodes), the deterministic policy is evaluated
  (``Validation``); at a mean reward >= STOP_AT (490) training stops.
- Snapshots (``snapshot_every`` > 0): the policy every that many env steps, kept in the run's
  ``snapshots/`` across a resume and shipped beside the policy in ``<policy>_snapshots/`` with
  an index.json: SAC's side of the conjecture study's samples axis (studies/sac_snapshots.py).
- Shipping: the policy goes to ``out_dir/sac_<sensor>_l0_<l0><variant>.zip`` with its ``.json``
  metadata (``policy_metadata``), the episode log (``_episodes.csv``) and the learning curve
  (``.png``).

``transfer_cell`` ships another sensor's policy of the same l0 as this cell's, after the same
validation with this cell's perception; nothing is trained.

The variant (``TrainingConfig.variant``) names an ablation: ``_critic-z``, ``_raw``, ``_uK``
(K forces, other than the shipped 10), then the plant's suffix (``_rod``), always last.

Why one module of about 420 lines: training, checkpointing, validation, early stopping and
shipping share one run directory's layout and one TrainingConfig, and read in the order a run
goes; the networks, env, features, episode log and report are their own modules.
"""
from __future__ import annotations

import json
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from cartpole_sim.cells import DEFAULT_POLE_MODEL, PLANT_SUFFIX, cell_name, check_pole_model, sac_file
from cartpole_sim.plant.model import CartpoleParams

from cartpole_control.sac import episode_log
from cartpole_control.sac.best_checkpoints import BestCheckpoints
from cartpole_control.evaluation.delay import DelayedController
from cartpole_control.evaluation.rollout import evaluate
from cartpole_control.sac.policy import load_sac, DEFAULT_FORCES, POLICY_DIR, SHIPPED_FORCES, SacController, observation_name
from cartpole_control.sac.networks import ALPHA, APPENDIX_F, NET_ARCH, make_sac
from cartpole_control.sac.z_features import ORDER, feature_scales
from cartpole_control.sac.z_history import HISTORY
from cartpole_control.sac.z_history_env import WithState, ZHistoryEnv, random_force_histories

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA_DIR = os.path.join(ROOT, "data", "sac")
EVAL_EPISODES = 20  # deterministic episodes per validation
EVAL_SEED_OFFSET = 10_000  # the validation's episodes are drawn from seed + 10,000, never trained on
SCALE_SEED_OFFSET = 20_000  # the random-force histories that set the feature scales: seed + 20,000
STOP_AT = 490.0  # a validation mean reward at or above this stops training
RECENT = episode_log.WINDOW  # training episodes whose mean reward is compared with eval_trigger
BUFFER_CAP = 1_000_000  # replay buffer size: the budget, at most this many transitions
CHECKPOINT_FILES = ("checkpoint.zip", "replay.pkl", "progress.json", "episodes.csv")


class TrainingError(RuntimeError):
    """A cell that cannot be trained or transferred as asked; the message says what to run."""


@dataclass(frozen=True)
class TrainingConfig:
    """What train_cell and transfer_cell do for every cell (the flags of scripts/train_sac.py)."""

    steps: int = 200_000  # env-step budget per cell
    max_episodes: int = 10_000  # episode budget per cell (the paper's 10,000)
    learning_starts: int = 1000  # random-action steps before the first update
    batch_size: int = 256  # SAC minibatch (not in Appendix F)
    checkpoint_every: int = 10_000  # env steps between checkpoints
    scale_steps: int = 4000  # random-force steps whose histories set the actor's feature scales
    eval_trigger: float = 450.0  # mean of the last 20 training rewards that triggers a validation
    seed: int = 0
    fresh: bool = False  # ignore (and delete) an existing checkpoint
    critic: str = "state"  # what the critics read: "state" (shipped) or "z" (Appendix F)
    actor_input: str = "differences"  # "differences" (shipped) or "raw" (the history / its spread)
    forces: int = DEFAULT_FORCES  # K: the actor also reads the last K forces it sent
    feature_window: int = 0  # W: the actor's basis smooths over the newest W estimates (0: stride-1)
    delay: int = 0  # [periods] the pipeline answers this late (z_history_env, evaluation/delay.py)
    pole_model: str = DEFAULT_POLE_MODEL
    force_duty: float = 1.0  # share of each period the force acts (CartpoleParams; 0.2: the paper's code)
    select_best: int = 0  # K > 0: keep the top K checkpoints by running reward, ship the best (best_checkpoints.py)
    snapshot_every: int = 0  # N > 0: keep the policy every N env steps, shipped in <policy>_snapshots/
    out_dir: str = POLICY_DIR  # where the policy, its metadata, log and curve go
    data_dir: str = DATA_DIR  # where each run's checkpoints and episode log go

    def __post_init__(self) -> None:
        if self.forces < 0:
            raise ValueError("--forces must be >= 0")
        if self.delay < 0:
            raise ValueError("--delay must be >= 0 periods")
        if self.steps < 1 or self.max_episodes < 1 or self.checkpoint_every < 1 or self.scale_steps < 2:
            raise ValueError("--steps, --max-episodes and --checkpoint-every must be >= 1, --scale-steps >= 2")
        if self.critic not in ("state", "z"):
            raise ValueError(f"critic must be 'state' or 'z', got {self.critic!r}")
        if self.actor_input not in ("differences", "raw"):
            raise ValueError(f"actor_input must be 'differences' or 'raw', got {self.actor_input!r}")
        check_pole_model(self.pole_model)
        if self.select_best < 0:
            raise ValueError("--select-best must be >= 0")
        if self.snapshot_every < 0:
            raise ValueError("--snapshot-every must be >= 0 env steps")
        if not 0.0 < self.force_duty <= 1.0:
            raise ValueError(f"--force-duty must be in (0, 1], got {self.force_duty!r}")
        if self.feature_window and not ORDER < self.feature_window <= HISTORY // 2:
            raise ValueError(f"--feature-window must be 0 or in [{ORDER + 1}, {HISTORY // 2}] (the basis is "
                             f"numerically singular beyond), got {self.feature_window}")
        if self.feature_window and self.actor_input != "differences":
            raise ValueError("--feature-window needs --actor-input differences")

    @classmethod
    def from_namespace(cls, namespace) -> "TrainingConfig":
        """The config of an argparse namespace with (at least) one attribute per field."""
        return cls(**{f.name: getattr(namespace, f.name) for f in fields(cls)})

    def variant(self, sensor: str | None = None) -> str:
        """What the ablation changes, the plant's suffix last ('_critic-z', '_raw', '_uK',
        '_rod'). With `sensor`, the end of that cell's policy name: '_uK' where K is not the
        sensor's shipped K (sac.SHIPPED_FORCES), so '' for the shipped recipe of every sensor.
        Without, the end of a run directory's name: '_uK' where K is not train_sac.py's default
        (a run directory's name does not depend on the sensor's recipe)."""
        parts = ([] if self.critic == "state" else ["_critic-z"]) + \
            ([] if self.actor_input == "differences" else ["_raw"])
        reference = DEFAULT_FORCES if sensor is None else SHIPPED_FORCES[sensor]
        parts += [f"_u{self.forces}"] if self.forces != reference else []
        parts += [f"_d{self.delay}"] if self.delay else []
        parts += [f"_duty{self.force_duty:g}"] if self.force_duty != 1.0 else []
        return "".join(parts) + PLANT_SUFFIX[self.pole_model]

    def plant(self) -> CartpoleParams:
        """The simulated plant the runs train and validate on."""
        return CartpoleParams(pole_model=self.pole_model, force_duty=self.force_duty)

    def flags(self) -> str:
        """The scripts/train_sac.py flags that name this config's files (those not at default)."""
        default = TrainingConfig()
        out = [f"--{f.replace('_', '-')} {getattr(self, f)}" for f in ("critic", "actor_input", "forces", "delay", "force_duty", "pole_model")
               if getattr(self, f) != getattr(default, f)]
        out += [f"--out-dir {self.out_dir}"] if os.path.abspath(self.out_dir) != os.path.abspath(POLICY_DIR) else []
        return " ".join(out)


def run_dir(sensor: str, fixation_m: float, config: TrainingConfig) -> str:
    """The run's data directory: data_dir/<sensor>_l0_<l0:.2f>_seed<seed><variant>[_w<W>]
    (a run with a smoothing window never resumes one without, or with another)."""
    window = f"_w{config.feature_window}" if config.feature_window else ""
    return os.path.join(config.data_dir, f"{cell_name(sensor, fixation_m)}_seed{config.seed}{config.variant()}{window}")


def policy_stem(sensor: str, fixation_m: float, config: TrainingConfig) -> str:
    """out_dir/sac_<sensor>_l0_<l0:.2f><variant(sensor)>, without extension (.zip, .json, .png,
    _episodes.csv follow); for the sensor's shipped recipe cells.sac_file's name of the plant's
    policy (so `--forces 50` on RGB writes the file the graph loads, and the default 10 on RGB
    a policy named _u10)."""
    return os.path.join(config.out_dir, os.path.splitext(sac_file(sensor, fixation_m))[0] + config.variant(sensor))


def train_command(sensor: str, fixation_m: float, config: TrainingConfig) -> str:
    """The command that trains the cell's policy under this config's names."""
    flags = config.flags()
    return f"python scripts/train_sac.py --fixations {fixation_m:g} --sensors {sensor}" + (f" {flags}" if flags else "")


class Validation:
    """The deterministic evaluation every run and transfer here is scored by: EVAL_EPISODES
    episodes of the cell's sim and perception, drawn from seed + EVAL_SEED_OFFSET (never trained
    on). The sim is seeded once, at construction: a run's first validation plays episodes 1-20
    of that seed, a later one of the same run the next 20 (as the shipped policies were scored).
    ``estimator``: share the training env's perception instead of loading it again."""

    def __init__(self, sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL, seed: int = 0,
                 estimator=None, episodes: int = EVAL_EPISODES, delay: int = 0, force_duty: float = 1.0) -> None:
        self.env = ZHistoryEnv(sensor, fixation_m, params=CartpoleParams(pole_model=pole_model, force_duty=force_duty),
                               estimator=estimator)
        self.seed = seed + EVAL_SEED_OFFSET
        self.env.sim.seed(self.seed)
        self.episodes = episodes
        self.delay = delay  # the policy answers this many periods late, as deployed (DelayedController)

    def __call__(self, policy) -> dict:
        """rollout.evaluate's score (mean_reward, success_rate, episodes, p25, p50, p75, stderr;
        not the per-episode rewards) of `policy`: an SB3 SAC model, run as the node runs it
        (SacController), or any controller with reset() and act(z [m]) -> force [N]."""
        ctrl = SacController(policy) if isinstance(policy, SAC) else policy
        if self.delay:
            ctrl = DelayedController(ctrl, self.delay)
        ev = evaluate(self.env.sim, ctrl, self.env.estimator, self.episodes)
        return {k: v for k, v in ev.items() if k != "rewards"}

    def restart(self) -> None:
        """Back to the stream's first episode: the next call plays the first call's episodes."""
        self.env.sim.seed(self.seed)

    def close(self) -> None:
        self.env.close()

    def __enter__(self) -> "Validation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def should_validate(rewards: Sequence[float], last_validated_at: int, trigger: float) -> bool:
    """Whether the episode just logged triggers a validation: the last RECENT rewards average at
    least `trigger`, and at least RECENT episodes ended since the last validation (episode count
    `last_validated_at`; -1 for none)."""
    recent = rewards[-RECENT:]
    return len(recent) == RECENT and float(np.mean(recent)) >= trigger and \
        len(rewards) - last_validated_at >= RECENT


def resumed_wall_s(cell_dir: str, resumed_at: int) -> float:
    """The wall time [s] of the runs a resumed one continues (progress.json), 0 for a new run."""
    path = os.path.join(cell_dir, "progress.json")
    if not resumed_at or not os.path.exists(path):
        return 0.0
    with open(path) as f:
        return float(json.load(f).get("wall_s", 0.0))


class Progress(BaseCallback):
    """Episode log, progress bar, checkpoints and early stopping of a run.

    On construction the log in `cell_dir` is truncated to the episodes that ended by
    `resumed_at` env steps (the checkpoint the model was loaded from). After each episode:
    append it to the log; if should_validate, call `evaluate_fn(model)` and stop training when
    its mean_reward >= STOP_AT (``stopped_early``: at_steps, episodes, evaluation). Every
    `checkpoint_every` env steps and at the end: checkpoint. Training also stops at
    `max_episodes` episodes. Every `snapshot_every` env steps (if > 0) the model also goes to
    snapshot_path(cell_dir, steps)."""

    def __init__(self, cell_dir: str, total: int, max_episodes: int, checkpoint_every: int,
                 evaluate_fn: Callable[[SAC], dict], resumed_at: int = 0, eval_trigger: float = 450.0,
                 keep_best: int = 0, snapshot_every: int = 0) -> None:
        super().__init__()
        self.eval_trigger = eval_trigger
        self.cell_dir, self.total, self.max_episodes = cell_dir, total, max_episodes
        self.checkpoint_every, self.evaluate_fn = checkpoint_every, evaluate_fn
        self.snapshot_every = snapshot_every
        self.csv_path = os.path.join(cell_dir, "episodes.csv")
        self.rewards: list[float] = episode_log.truncate_log(self.csv_path, resumed_at)
        # the paper's selection: the top keep_best checkpoints by running reward (none if 0)
        self.best = BestCheckpoints(os.path.join(cell_dir, "best"), keep_best, len(self.rewards)) if keep_best else None
        self.t0 = time.monotonic()
        self.wall_before = resumed_wall_s(cell_dir, resumed_at)
        self.bar: tqdm | None = None
        self.stopped_early: dict | None = None
        self.last_eval_at = -1

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, unit="step", desc="sac")

    def wall(self) -> float:
        """Wall time [s] of the run, the runs it resumes included."""
        return self.wall_before + time.monotonic() - self.t0

    def _on_step(self) -> bool:
        self.bar.update(1)
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done and self.episode_end(float(info.get("steps", 0))):
                return False
        if self.model.num_timesteps % self.checkpoint_every == 0:
            self.checkpoint()
        if self.snapshot_every and self.model.num_timesteps % self.snapshot_every == 0:
            self.model.save(snapshot_path(self.cell_dir, self.model.num_timesteps))
        return len(self.rewards) < self.max_episodes

    def episode_end(self, reward: float) -> bool:
        """Log an episode of `reward` steps; validate if due; True to stop training."""
        self.rewards.append(reward)
        episode_log.append_episode(self.csv_path, len(self.rewards), self.model.num_timesteps, reward, self.wall())
        self.bar.set_postfix(episodes=len(self.rewards), recent=f"{np.mean(self.rewards[-RECENT:]):.0f}")
        if self.best is not None:
            self.best.offer(self.rewards, self.model.num_timesteps, self.model.save)
        if not should_validate(self.rewards, self.last_eval_at, self.eval_trigger):
            return False
        self.last_eval_at = len(self.rewards)
        ev = self.evaluate_fn(self.model)
        tqdm.write(f"evaluation at {self.model.num_timesteps} steps: mean reward {ev['mean_reward']:.1f}, "
                   f"success {ev['success_rate']:.2f}", file=sys.stderr)
        if ev["mean_reward"] < STOP_AT:
            return False
        self.stopped_early = {"at_steps": self.model.num_timesteps, "episodes": len(self.rewards), "evaluation": ev}
        return True

    def checkpoint(self) -> None:
        """Model, replay buffer and progress.json (env_steps, episodes, wall_s) to cell_dir."""
        self.model.save(os.path.join(self.cell_dir, "checkpoint.zip"))
        self.model.save_replay_buffer(os.path.join(self.cell_dir, "replay.pkl"))
        with open(os.path.join(self.cell_dir, "progress.json"), "w") as f:
            json.dump({"env_steps": self.model.num_timesteps, "episodes": len(self.rewards), "wall_s": self.wall()}, f)

    def _on_training_end(self) -> None:
        self.checkpoint()
        self.bar.close()


def snapshot_path(cell_dir: str, env_steps: int) -> str:
    """Where a run keeps its policy snapshot at `env_steps`: cell_dir/snapshots/steps_<N>.zip."""
    return os.path.join(cell_dir, "snapshots", f"steps_{env_steps:07d}.zip")


def ship_snapshots(cell_dir: str, stem: str, meta: dict, upto: int) -> str:
    """Copy the run's snapshots taken by `upto` env steps to <stem>_snapshots/ with index.json
    (the cell, the run's command and seed, and per snapshot its env_steps and file); returns the
    directory. A snapshot of a checkpoint's future that a resume dropped is left out."""
    out = stem + "_snapshots"
    shutil.rmtree(out, ignore_errors=True)  # an earlier shipping's files are not this run's
    os.makedirs(out)
    src = os.path.join(cell_dir, "snapshots")
    shots = []
    for name in sorted(os.listdir(src)) if os.path.isdir(src) else []:
        steps = int(name[len("steps_"):-len(".zip")])
        if steps <= upto:
            shutil.copy(os.path.join(src, name), os.path.join(out, name))
            shots.append({"env_steps": steps, "file": name})
    index = {k: meta[k] for k in ("sensor", "fixation", "pole_model", "command", "seed") if k in meta}
    with open(os.path.join(out, "index.json"), "w") as f:
        json.dump({**index, "snapshots": shots}, f, indent=1)
    return out


def plot_curve(csv_path: str, png: str, title: str) -> None:
    """The learning curve of an episode log: reward per episode and its running mean of 20,
    against the episode and against env steps; nothing for an empty log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, rew = episode_log.read_log(csv_path)
    if not len(rew):
        return
    run = episode_log.running_mean(rew)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    axes[0].plot(np.arange(1, len(rew) + 1), rew, alpha=0.3)
    axes[0].plot(np.arange(len(rew) - len(run) + 1, len(rew) + 1), run)
    axes[0].set_xlabel("episode")
    axes[1].plot(steps.astype(float), rew, alpha=0.3)
    axes[1].plot(steps[len(steps) - len(run):].astype(float), run)
    axes[1].set_xlabel("env steps")
    for ax in axes:
        ax.set_ylabel("episode reward")
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def load_or_create_model(sensor: str, z_env: ZHistoryEnv, env: WithState, cell_dir: str,
                         config: TrainingConfig) -> SAC:
    """The run's checkpoint with its replay buffer, unless `config.fresh` or there is none; then
    a new SAC (the old run's files deleted) with feature scales from `config.scale_steps` steps
    of random forces through the cell's perception. TrainingError for a checkpoint of other
    networks."""
    ckpt = os.path.join(cell_dir, "checkpoint.zip")
    if os.path.exists(ckpt) and not config.fresh:
        try:
            model = load_sac(ckpt, env=env)
        except ValueError as e:  # a checkpoint of the raw-MLP networks this script trained before
            raise TrainingError(f"{ckpt} does not fit the current networks ({e}); rerun with --fresh") from e
        model.load_replay_buffer(os.path.join(cell_dir, "replay.pkl"))
        print(f"resuming {cell_dir} at {model.num_timesteps} steps", file=sys.stderr)
        return model
    for old in CHECKPOINT_FILES:
        if os.path.exists(os.path.join(cell_dir, old)):
            os.remove(os.path.join(cell_dir, old))
    shutil.rmtree(os.path.join(cell_dir, "snapshots"), ignore_errors=True)  # the old run's, not this one's
    order = ORDER if config.actor_input == "differences" else 0
    histories = random_force_histories(z_env, config.scale_steps, config.seed + SCALE_SEED_OFFSET)
    scales = feature_scales(histories, order, config.feature_window)
    env.reset(seed=config.seed)
    return make_sac(env, sensor, scales, config.seed, config.batch_size, min(config.steps, BUFFER_CAP),
                    config.learning_starts, config.critic, config.feature_window)


def policy_metadata(sensor: str, fixation_m: float, config: TrainingConfig, command: str, *, env_steps: int,
                    episodes: int, wall_s: float, stopped_early: dict | None, evaluation: dict,
                    scales: Sequence[float], history: int, training_log: str) -> dict:
    """The .json beside a trained policy: the cell, command, seed, observation, budgets, what
    was used (env_steps, episodes, wall_s [s]), early stopping, the evaluation, the
    hyperparameters and networks (feature_scales_m [m]), the machine and the run's log."""
    forces, window = config.forces, config.feature_window
    basis = f"orders 0-{len(scales) - 1}" + (f", least-squares over the newest {window}" if window else "")
    actor = (f"z history -> z_features.DifferenceFeatures ({basis})"
             + (f", beside the last {forces} forces / limit" if forces else "") + " -> 256-256 ReLU")
    critics = ("sim state (h, h', theta, theta') -> 256-256 ReLU (training only)" if config.critic == "state"
               else "the actor's input layer on the z history -> 256-256 ReLU")
    return {"sensor": sensor, "fixation": fixation_m, "pole_model": config.pole_model,
            "force_duty": config.force_duty, "seed": config.seed,
            "command": command, "observation": observation_name(forces), "delay": config.delay,
            "budget": {"env_steps": config.steps, "max_episodes": config.max_episodes},
            "early_stopping": {"eval_trigger": config.eval_trigger, "stop_at": int(STOP_AT),
                               "eval_episodes": EVAL_EPISODES},
            "paper_budget": {"max_episodes": 10000, "steps_to_converge": "over 500k (Fig. 5)"},
            "env_steps": int(env_steps), "episodes": episodes, "wall_s": wall_s,
            "stopped_early": stopped_early, "evaluation": evaluation,
            "hyperparameters": {"alpha": ALPHA[sensor], "tau": APPENDIX_F["tau"], "gamma": APPENDIX_F["gamma"],
                                "lr": APPENDIX_F["learning_rate"], "net_arch": list(NET_ARCH),
                                "batch_size": config.batch_size, "history": history, "forces": forces},
            "networks": {"actor": actor, "critics": critics, "feature_scales_m": list(scales),
                         "feature_window": window, "scale_steps": config.scale_steps},
            "machine": f"{platform.machine()}, {os.cpu_count()} cpus, torch {torch.__version__}",
            "training_log": os.path.relpath(training_log, ROOT)}


def train_cell(sensor: str, fixation_m: float, config: TrainingConfig, command: str) -> dict:
    """Train (or resume) the cell's run and ship its policy (module docstring). Returns the
    summary {fixation, sensor, env_steps, episodes, wall_s, mean_reward, success_rate}."""
    cell_dir = run_dir(sensor, fixation_m, config)
    os.makedirs(cell_dir, exist_ok=True)
    z_env = ZHistoryEnv(sensor, fixation_m, params=config.plant(), forces=config.forces,
                        delay=config.delay)
    env, validation = WithState(z_env), None
    try:
        model = load_or_create_model(sensor, z_env, env, cell_dir, config)
        validation = Validation(sensor, fixation_m, config.pole_model, config.seed, estimator=z_env.estimator,
                                delay=config.delay, force_duty=config.force_duty)
        cb = Progress(cell_dir, config.steps, config.max_episodes, config.checkpoint_every, validation,
                      model.num_timesteps, config.eval_trigger, config.select_best, config.snapshot_every)
        remaining = config.steps - model.num_timesteps
        if remaining > 0 and len(cb.rewards) < config.max_episodes:
            model.learn(total_timesteps=remaining, callback=cb, reset_num_timesteps=False)
        final = cb.stopped_early["evaluation"] if cb.stopped_early else validation(model)
        stem = policy_stem(sensor, fixation_m, config)
        os.makedirs(os.path.dirname(stem), exist_ok=True)
        model.save(stem + ".zip")
        plot_curve(cb.csv_path, stem + ".png", f"SAC {sensor}, l0 = {fixation_m}")
        meta = policy_metadata(sensor, fixation_m, config, command, env_steps=model.num_timesteps,
                               episodes=len(cb.rewards), wall_s=cb.wall(), stopped_early=cb.stopped_early,
                               evaluation=final, scales=model.policy_kwargs["features_extractor_kwargs"]["scales"],
                               history=z_env.history.buf.shape[0], training_log=cb.csv_path)
        with open(stem + ".json", "w") as f:
            json.dump(meta, f, indent=1)
        shutil.copy(cb.csv_path, stem + "_episodes.csv")
        if cb.best is not None:
            ship_selected(cb.best, stem, meta, validation, model)
        if config.snapshot_every:
            ship_snapshots(cell_dir, stem, meta, model.num_timesteps)
    finally:
        env.close()
        if validation is not None:
            validation.close()
    return {"fixation": fixation_m, "sensor": sensor, "env_steps": meta["env_steps"], "episodes": meta["episodes"],
            "wall_s": meta["wall_s"], "mean_reward": final["mean_reward"], "success_rate": final["success_rate"]}


def select(candidates: list[dict], final: dict, evaluate: Callable[[str | SAC], dict], final_model: SAC) -> dict:
    """The paper's selection, then ours among it: each candidate (best_checkpoints entries,
    best running reward first) and the final model scored by `evaluate` (the same episodes for
    each); the chosen is the highest mean reward (the earlier in the list on a tie, the final
    last). Returns {"candidates": [entry + evaluation], "final": evaluation, "chosen": the
    chosen entry, or {"episode": "final", ...}}."""
    scored = [{**c, "evaluation": evaluate(c["path"])} for c in candidates]
    last = {"episode": "final", "env_steps": final["env_steps"], "evaluation": evaluate(final_model)}
    chosen = max(scored + [last], key=lambda c: c["evaluation"]["mean_reward"])
    return {"candidates": scored, "final": last, "chosen": chosen}


def ship_selected(best: BestCheckpoints, stem: str, meta: dict, validation: "Validation", model: SAC) -> None:
    """Ship the selected checkpoint as <stem>_best<K> (.zip and .json: the run's metadata with
    the selection and the chosen policy's evaluation); the run's last policy stays at <stem>."""
    def evaluate(policy):
        validation.restart()
        return validation(SacController.load(policy) if isinstance(policy, str) else policy)

    sel = select(best.candidates(), {"env_steps": meta["env_steps"]}, evaluate, model)
    out = f"{stem}_best{best.keep}"
    chosen = sel["chosen"]
    if chosen["episode"] == "final":
        model.save(out + ".zip")
    else:
        shutil.copy(chosen["path"], out + ".zip")
    rel = lambda c: {**c, "path": os.path.relpath(c["path"], ROOT)} if "path" in c else c  # noqa: E731
    selection = {"rule": f"the top {best.keep} checkpoints by the running reward of the last 100 training "
                         f"episodes, saved every 10 episodes (the paper's train_rl_sac.py and "
                         f"evaluate_best_models.py), and the run's last policy, each on the same "
                         f"{EVAL_EPISODES} validation episodes; the highest mean reward ships",
                 "candidates": [rel(c) for c in sel["candidates"]], "final": sel["final"], "chosen": rel(chosen)}
    with open(out + ".json", "w") as f:
        json.dump({**meta, "evaluation": chosen["evaluation"], "selection": selection}, f, indent=1)


def transfer_cell(sensor: str, fixation_m: float, source: str, config: TrainingConfig, command: str) -> dict:
    """Ship the `source` sensor's policy of this l0 (and variant) as this cell's, after the
    Validation with this cell's perception; its .json is the source's with this sensor, command
    and evaluation, and ``trained_on`` (the source's sensor, policy, command, evaluation). No
    training. TrainingError, naming the command that makes it, where the source is missing."""
    src = policy_stem(source, fixation_m, config)
    if not os.path.exists(src + ".zip"):
        raise TrainingError(f"--transfer-from {source}: no policy at {src}.zip; train it with "
                            f"{train_command(source, fixation_m, config)}")
    with open(src + ".json") as f:
        src_meta = json.load(f)
    with Validation(sensor, fixation_m, config.pole_model, config.seed, force_duty=config.force_duty) as validation:
        ev = validation(SacController.load(src + ".zip", observation=observation_name(config.forces)))
    out = policy_stem(sensor, fixation_m, config)
    for ext in (".zip", ".png", "_episodes.csv"):
        shutil.copy(src + ext, out + ext)
    meta = {**src_meta, "sensor": sensor, "command": command, "evaluation": ev,
            "trained_on": {"sensor": source, "policy": os.path.relpath(src + ".zip", ROOT),
                           "command": src_meta["command"], "evaluation": src_meta["evaluation"]}}
    with open(out + ".json", "w") as f:
        json.dump(meta, f, indent=1)
    print(f"{sensor} l0={fixation_m}: the {source} policy scores {ev['mean_reward']:.1f} "
          f"(success {ev['success_rate']:.2f}) with this perception -> {os.path.relpath(out, ROOT)}.zip",
          file=sys.stderr)
    return {"fixation": fixation_m, "sensor": sensor, "trained_on": source, "env_steps": meta["env_steps"],
            "mean_reward": ev["mean_reward"], "success_rate": ev["success_rate"]}


def train_cells(fixations: Sequence[float], sensors: Sequence[str], config: TrainingConfig, command: str,
                transfer_from: str | None = None) -> list[dict]:
    """train_cell (or, with `transfer_from`, transfer_cell from that sensor) for every fixation
    and sensor, fixations outer; the transfer's source sensor itself is skipped. One torch
    thread (the runs share the CPUs with the sim)."""
    torch.set_num_threads(1)
    if transfer_from:
        return [transfer_cell(s, f, transfer_from, config, command)
                for f in fixations for s in sensors if s != transfer_from]
    return [train_cell(s, f, config, command) for f in fixations for s in sensors]
