"""Episode rules of the paper (Sec. 3.1): initial states, termination, reward.

An episode starts from x(0) ~ U[-0.05, 0.05]^4 (m, m/s, rad, rad/s), earns reward 1 for every
step survived, and ends after 500 steps (success), when |h| > 0.6 m or |theta| > 15 deg.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_STEPS, X_LIMIT, THETA_LIMIT = "max_steps", "x_limit", "theta_limit"
END_REASONS = (MAX_STEPS, X_LIMIT, THETA_LIMIT)


@dataclass(frozen=True)
class EpisodeRules:
    max_steps: int = 500
    x_limit_m: float = 0.6
    theta_limit_rad: float = math.radians(15.0)
    init_range: float = 0.05

    def initial_state(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(-self.init_range, self.init_range, 4)

    def failure(self, state) -> str | None:
        """x_limit or theta_limit if the state is outside the allowed box, else None."""
        if abs(state[0]) > self.x_limit_m:
            return X_LIMIT
        if abs(state[2]) > self.theta_limit_rad:
            return THETA_LIMIT
        return None

    def end_reason(self, state, steps: int) -> str | None:
        """Why an episode that has survived `steps` steps ends now, or None if it goes on.

        A failure takes precedence over the step limit on the 500th step.
        """
        reason = self.failure(state)
        if reason is None and steps >= self.max_steps:
            reason = MAX_STEPS
        return reason


def score(rewards, max_steps: int = 500) -> dict:
    """Mean reward, success rate (reached max_steps), reward percentiles 25/50/75 and the
    standard error of the mean of a list of episode rewards (steps survived)."""
    r = np.asarray(rewards, float)
    if r.size == 0:
        raise ValueError("no episodes to score")
    return {"episodes": int(r.size), "mean_reward": float(r.mean()),
            "success_rate": float(np.mean(r >= max_steps)),
            "p25": float(np.percentile(r, 25)), "p50": float(np.percentile(r, 50)),
            "p75": float(np.percentile(r, 75)),
            "stderr": float(r.std(ddof=1) / np.sqrt(r.size)) if r.size > 1 else 0.0}
