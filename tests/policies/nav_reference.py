"""Shared helpers of the analytic navigation policy tests: the core reference and a seeded rollout."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from rantzer_envs.core.navigation import grad_phi
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy


def core_velocity(fields: dict[str, Any], i: int, k_a: float, repulsion: RepulsiveProfile) -> np.ndarray:
    """``-grad phi`` of row ``i`` of decoded observations, from its valid obstacle rows (robot at the origin)."""
    valid = fields["obstacle_valid"][i]
    return -grad_phi(
        np.zeros(2),
        fields["goal"][i],
        k_a,
        fields["obstacle_offset"][i][valid],
        fields["obstacle_radius"][i][valid],
        repulsion,
    )


def run(env: gym.Env, policy: AnalyticNavPolicy, steps: int) -> tuple[dict, np.ndarray, int]:
    """Roll ``policy`` out from ``env.reset(seed=0)`` for at most ``steps``: last info, last obs, steps taken."""
    obs, info = env.reset(seed=0)
    for t in range(steps):
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return info, obs, t + 1
    return info, obs, steps
