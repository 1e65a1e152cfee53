"""Episodes in-process: a controller on a perception's z in the project's Simulation.

The same Simulation, episode rules and FixationEstimator as the graph, without ROS; used for
cross-validation of epsilon, the stabilized-angle bisection and the graph-vs-env cross-check.
"""
from __future__ import annotations

from cartpole_sim.plant.episode import score
from cartpole_sim.plant.simulation import Simulation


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
