"""Small untrained GoalFramePolicy models and the observations they are tested on."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO

from rantzer_envs.sb3.goal_frame import GoalFramePolicy


def tiny_model(env_id: str, seed: int, count: int, stride: int, **policy_kwargs: Any) -> tuple[PPO, np.ndarray]:
    """A PPO ``GoalFramePolicy`` (32 x 32) on ``env_id`` and ``count`` observations: observation ``i`` after
    ``i * stride`` random steps from reset seed ``i`` (some away from the start, a few with obstacles in range)."""
    env = gym.make(env_id)
    kw = {"net_arch": [32, 32], **policy_kwargs}
    model = PPO(GoalFramePolicy, env, n_steps=64, batch_size=64, n_epochs=1, device="cpu", seed=seed, policy_kwargs=kw)
    obs = []
    for i in range(count):
        o, _ = env.reset(seed=i)
        for _ in range(i * stride):
            o, _, term, _, _ = env.step(env.action_space.sample())
            if term:
                o, _ = env.reset(seed=100 + i)
        obs.append(o)
    return model, np.stack(obs)
