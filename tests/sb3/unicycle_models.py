"""The unicycle env and the observations the offset-frame policy tests share."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import rantzer_envs  # noqa: F401  (registers the envs)

#: The env of the offset-frame tests: a unicycle among random scenes of 12 obstacles.
ENV_KWARGS = {"kinematics": "unicycle", "random_scenes": {"num_obstacles": 12}}


def unicycle_env() -> gym.Env:
    """``RantzerNav-v1`` with :data:`ENV_KWARGS`."""
    return gym.make("RantzerNav-v1", **ENV_KWARGS)


def unicycle_observations(n: int = 24) -> np.ndarray:
    """``n`` observations of one seeded random walk (reset seed 3, uniform actions from ``default_rng(0)``)."""
    env = unicycle_env()
    obs, _ = env.reset(seed=3)
    out = [obs]
    rng = np.random.default_rng(0)
    while len(out) < n:
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append(obs)
        if term or trunc:
            obs, _ = env.reset()
    return np.stack(out)


def reflect_table(obs: np.ndarray) -> np.ndarray:
    """The robot-frame tables ``obs`` ``(n, 2 + 4 K + 12)`` reflected about the heading: every offset's ``y``
    negated."""
    out = obs.copy()
    k = (obs.shape[1] - 2 - 12) // 4
    out[:, 1] *= -1
    out[:, 3 : 2 + 4 * k : 4] *= -1
    out[:, 2 + 4 * k + 1 :: 3] *= -1
    return out
