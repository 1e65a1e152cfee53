"""The SAC controller at run time: a trained stable-baselines3 policy on the z history.

``SacController.load(path)`` checks that the policy fits (observation: the H-value z history,
alone or as the "z" entry of the training env's Dict, optionally with the last K forces as its
"u" entry; one action) and fails with a clear message otherwise; ``act(z)`` appends z, runs the
actor deterministically (the mean action), appends the force it returns to its own force
history (where the policy reads one) and returns the force [N]; ``reset()`` clears both
histories. Only the actor runs: the critics of a shipped policy read the sim's state
(sac/networks.py), which a deployed controller never has.

What a policy reads is named by ``observation_name``: "z" (the z history alone, Appendix F)
or "z+uK" (and the last K forces). ``shipped_observation(sensor)`` is what a sensor's shipped
policies read: the last 10 forces on true z and depth, the last 50 on RGB, whose CNN error the
actor can only average out over a window whose forces it knows (README, SAC).
"""
from __future__ import annotations

import importlib
import json
import os
import sys

import numpy as np

from cartpole_sim.cells import DEFAULT_POLE_MODEL, check_same_plant, sac_file

from cartpole_control.sac.z_history import HISTORY, ForceHistory, ZHistory

POLICY_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "policies")
DEFAULT_FORCES = 10  # K of train_sac.py's default: the last 10 forces beside the z history (README, SAC)
SHIPPED_FORCES = {"true": 10, "depth": 10, "rgb": 50}  # K of each sensor's shipped policies (README, SAC)


# A saved policy pickles its networks' classes by module name. Policies and checkpoints saved
# before the SAC modules moved into cartpole_control/sac/ (CHANGELOG) name the old modules.
MOVED_MODULES = {"cartpole_control.sac_networks": "cartpole_control.sac.networks",
                 "cartpole_control.z_features": "cartpole_control.sac.z_features"}


def load_sac(path: str, **kwargs):
    """stable_baselines3.SAC.load(path, device="cpu", **kwargs), also for a file saved before
    the move (its old module names are bound to the new modules first)."""
    from stable_baselines3 import SAC

    for old, new in MOVED_MODULES.items():
        if old not in sys.modules:
            sys.modules[old] = importlib.import_module(new)
    return SAC.load(path, device="cpu", **kwargs)


def policy_path(sensor: str, fixation_m: float, pole_model: str = DEFAULT_POLE_MODEL, recipe: str = "shipped") -> str:
    """The policy of a cell and recipe (cells.sac_file: sac_<sensor>_l0_<l0>[<recipe>][_rod].zip)."""
    return os.path.join(POLICY_DIR, sac_file(sensor, fixation_m, pole_model, recipe))


def recipe_observation(sensor: str, recipe: str = "shipped") -> str:
    """What a recipe's policies read: the shipped ones shipped_observation(sensor), the paper's
    the z history alone ("z")."""
    return shipped_observation(sensor) if recipe == "shipped" else "z"


def history_length(observation_space) -> int | None:
    """H of a policy's z history: a Box (H,) or a Dict with "z" (H,); None if neither."""
    from gymnasium import spaces

    if isinstance(observation_space, spaces.Dict):
        observation_space = observation_space.spaces.get("z")
    if isinstance(observation_space, spaces.Box) and len(observation_space.shape) == 1:
        return int(observation_space.shape[0])
    return None


def force_history_length(observation_space) -> int:
    """K of a policy's force history (the Dict's "u" entry), 0 where it reads none."""
    from gymnasium import spaces

    if isinstance(observation_space, spaces.Dict) and "u" in observation_space.spaces:
        return int(observation_space.spaces["u"].shape[0])
    return 0


def observation_name(forces: int) -> str:
    """"z" for the z history alone, "z+uK" with the last K forces."""
    return "z" if forces == 0 else f"z+u{forces}"


DEFAULT_OBSERVATION = observation_name(DEFAULT_FORCES)


def shipped_observation(sensor: str) -> str:
    """What the shipped policies of `sensor` (true | depth | rgb) read: "z+u10" or "z+u50"."""
    if sensor not in SHIPPED_FORCES:
        raise ValueError(f"sensor must be one of {sorted(SHIPPED_FORCES)}, got {sensor!r}")
    return observation_name(SHIPPED_FORCES[sensor])


class SacController:
    def __init__(self, model, force_limit_n: float = 10.0) -> None:
        import torch  # here, not at module level: the sweep driver imports policy_path only
        from gymnasium import spaces

        h, act = history_length(model.observation_space), model.action_space.shape
        if h is None or act != (1,):
            raise ValueError(f"policy observes {model.observation_space} and acts {act}; "
                             "expected a (H,) z history and one action")
        self.model, self.torch = model, torch
        self.dict_obs = isinstance(model.observation_space, spaces.Dict)  # the training env's {"z", ["u",] "state"}
        self.history = ZHistory(h)
        k = force_history_length(model.observation_space)
        self.forces = ForceHistory(k) if k else None
        self.observation = observation_name(k)
        self.limit = float(force_limit_n)

    @classmethod
    def load(cls, path: str, force_limit_n: float = 10.0, history: int = HISTORY,
             observation: str | None = None, pole_model: str | None = None) -> "SacController":
        """The policy at `path`; with `observation` ("z", "z+uK") it must read exactly that, with
        `pole_model` its metadata (the .json beside it; none: a point-mass policy) must name that
        plant."""
        if not os.path.exists(path):
            raise FileNotFoundError(f"no SAC policy at {path}. Train it with: python scripts/train_sac.py ...")
        if pole_model is not None:
            meta = os.path.splitext(path)[0] + ".json"
            record = {}
            if os.path.exists(meta):
                with open(meta) as f:
                    record = json.load(f)
            check_same_plant(record, pole_model, path)
        try:
            model = load_sac(path)
        except Exception as e:  # a corrupt or foreign file
            raise ValueError(f"{path} is not a stable-baselines3 SAC policy: {e}") from e
        h = history_length(model.observation_space)
        if h != history:
            raise ValueError(f"{path} observes {model.observation_space}, not the ({history},) z history")
        reads = observation_name(force_history_length(model.observation_space))
        if observation is not None and reads != observation:
            raise ValueError(f"{path} was trained on the observation {reads!r}, not {observation!r} "
                             f"('z': the z history alone; 'z+uK': and the last K forces). Load it with "
                             f"observation {reads!r}, or train one with python scripts/train_sac.py --forces K")
        return cls(model, force_limit_n)

    def reset(self) -> None:
        self.history.clear()
        if self.forces is not None:
            self.forces.clear()

    def act(self, z_m: float) -> float:
        z = self.torch.as_tensor(self.history.push(z_m)[None].copy())
        obs = {"z": z} if self.dict_obs else z
        if self.forces is not None:
            obs["u"] = self.torch.as_tensor(self.forces.buf[None].copy())
        with self.torch.no_grad():
            a = self.model.actor(obs, deterministic=True)
        u = float(np.clip(self.limit * float(a.reshape(-1)[0]), -self.limit, self.limit))
        if self.forces is not None:
            self.forces.push(u / self.limit)
        return u
