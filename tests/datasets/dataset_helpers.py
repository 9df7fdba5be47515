"""Shared helpers of the dataset tests: the env they record on and a direct rollout without Minari."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import rantzer_envs  # noqa: F401  (registers the envs)
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy, scene_gain

#: The env the dataset tests record on.
TEST_ENV_ID = "RantzerNav-v1"
#: Short enough that one of the three analytic:paper episodes below is truncated (123, 146 and 130 steps).
LIMIT = 140


def direct_rollout(seed: int, limit: int, **kwargs: Any) -> dict[str, Any]:
    """``analytic:paper`` on ``gymnasium.make(TEST_ENV_ID)`` from ``reset(seed=seed)``, without Minari."""
    env = gym.make(TEST_ENV_ID, max_episode_steps=limit)
    twin = gym.make(TEST_ENV_ID, max_episode_steps=limit, **kwargs) if kwargs else None
    obs, info = env.reset(seed=seed)
    recorded_obs = [twin.reset(seed=seed)[0] if twin else obs]
    policy = AnalyticNavPolicy.for_env(env, "paper")
    out: dict[str, list[Any]] = {k: [] for k in ("actions", "rewards", "terminations", "truncations", "distance")}
    out["is_success"], out["collision"] = [info["is_success"]], [info["collision"]]
    out["distance"].append(info["distance"])
    while True:
        action = np.asarray(policy.predict(obs)[0], dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        if twin:
            recorded_obs.append(twin.step(action)[0])
        else:
            recorded_obs.append(obs)
        out["actions"].append(action)
        out["rewards"].append(reward)
        out["terminations"].append(terminated)
        out["truncations"].append(truncated)
        for key in ("is_success", "collision", "distance"):
            out[key].append(info[key])
        if terminated or truncated:
            break
    result = {k: np.asarray(v) for k, v in out.items()}
    result["observations"] = np.stack(recorded_obs)
    result["gain"] = scene_gain(env.unwrapped.scene, "paper")
    return result
