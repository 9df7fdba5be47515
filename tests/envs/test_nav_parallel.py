"""RantzerNav in worker processes: SB3 SubprocVecEnv (spawn) and gymnasium AsyncVectorEnv by the string id."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

IDS = {"rantzer_envs:RantzerNav-v0": 34, "rantzer_envs:RantzerNav-v1": 46}


def sync_reference(env_id: str, num_envs: int, seed: int, actions: np.ndarray) -> list[np.ndarray]:
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync")
    out = [env.reset(seed=seed)[0]]
    out += [env.step(a)[0] for a in actions]
    env.close()
    return out


@pytest.mark.parametrize("env_id", list(IDS))
def test_async_vector_env_by_string_id_matches_sync(env_id: str) -> None:
    actions = np.random.default_rng(0).uniform(-1, 1, (30, 2, 2)).astype(np.float32)
    for context in (None, "spawn"):
        env = gym.make_vec(env_id, num_envs=2, vectorization_mode="async", vector_kwargs={"context": context})
        got = [env.reset(seed=4)[0]]
        got += [env.step(a)[0] for a in actions]
        env.close()
        expected = sync_reference(env_id, 2, 4, actions)
        assert all(np.array_equal(g, e) for g, e in zip(got, expected))


@pytest.mark.parametrize("env_id", list(IDS))
def test_sb3_subproc_vec_env_with_spawn(env_id: str) -> None:
    venv = make_vec_env(env_id, n_envs=2, seed=0, vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "spawn"})
    obs = venv.reset()
    assert obs.shape == (2, IDS[env_id])
    for _ in range(50):
        obs, rewards, dones, infos = venv.step(np.random.default_rng(1).uniform(-1, 1, (2, 2)).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
        assert all("is_success" in info and "reward_terms" in info for info in infos)
        assert dones.dtype == bool
    venv.close()
