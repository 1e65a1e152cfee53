"""Episodes in-process: a controller on a perception's z in the project's Simulation.

The same Simulation, episode rules and FixationEstimator as the graph, without ROS; used for
cross-validation of epsilon, the stabilized-angle bisection and the graph-vs-env cross-check.
"""
from __future__ import annotations

from cartpole_sim.episode import score
from cartpole_sim.simulation import Simulation


def run_episode(sim: Simulation, controller, estimator, state=None) -> int:
    """Steps survived from `state` (None: a draw from the episode rules) under the controller."""
    sim.start_episode(state)
    controller.reset()
    while True:
        u = controller.act(estimator.from_frame(sim.observe()))
        if sim.step(u) is not None:
            return sim.steps


def evaluate(sim: Simulation, controller, estimator, episodes: int) -> dict:
    """Mean reward (steps survived), success rate (reached max_steps) and the rewards."""
    rewards = [run_episode(sim, controller, estimator) for _ in range(episodes)]
    return {**score(rewards, sim.rules.max_steps), "rewards": rewards}


def shipped_controller(controller: str, sensor: str, fixation_m: float, pole_model: str = "point_mass"):
    """The controller the graph's node would load for the cell: 'hinf' (hinf.py's default
    method) or 'sac' (the shipped policy), of the cell's pole model."""
    if controller == "hinf":
        from .hinf import HinfController, controller_path

        return HinfController.from_file(controller_path(sensor, fixation_m, pole_model=pole_model),
                                        pole_model=pole_model)
    if controller == "sac":
        from .sac import SacController, policy_path

        return SacController.load(policy_path(sensor, fixation_m, pole_model), pole_model=pole_model)
    raise ValueError(f"controller must be 'hinf' or 'sac', got {controller!r}")


def env_episodes(env, controller, episodes: int, seed: int) -> list[int]:
    """Steps survived per episode through the Gymnasium env (z_history_env.ZHistoryEnv), the
    controller answering the newest z of each observation; the first reset seeds the env, as
    the sim node seeds its Simulation, so a seed gives the graph's initial states."""
    from .z_history_env import newest_z

    rewards = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed if ep == 0 else None)
        controller.reset()
        total, done = 0, False
        while not done:
            u = controller.act(newest_z(obs))
            obs, r, terminated, truncated, _ = env.step([u / env.force_scale_n])
            total, done = total + int(r), terminated or truncated
        rewards.append(total)
    return rewards
