"""GymVectorVecEnv: every Gymnasium autoreset mode gives exactly SB3 DummyVecEnv's transitions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from rantzer_envs.sb3 import GymVectorVecEnv
from rantzer_envs.sb3.vector_vec_env import unbatch_info

N = 3


def _make() -> gym.Env:
    return gym.make("CartPole-v1", max_episode_steps=15)


def _rollout(vec: VecEnv, steps: int) -> list[tuple]:
    vec.seed(5)
    vec.action_space.seed(0)
    rng = np.random.default_rng(1)
    out: list[tuple] = [(vec.reset().copy(),)]
    for _ in range(steps):
        obs, rew, done, infos = vec.step(rng.integers(0, 2, size=N))
        term = []
        for i in np.flatnonzero(done):
            term.append((i, infos[i]["TimeLimit.truncated"], infos[i]["terminal_observation"].copy()))
        out.append((obs.copy(), rew.copy(), done.copy(), term))
    return out


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_matches_dummy_vec_env(mode: AutoresetMode) -> None:
    ours = GymVectorVecEnv(SyncVectorEnv([_make for _ in range(N)], autoreset_mode=mode))
    assert ours.autoreset_mode == mode
    ref = DummyVecEnv([_make for _ in range(N)])
    a, b = _rollout(ours, 60), _rollout(ref, 60)
    n_trunc = n_term = 0
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        if len(x) > 1:
            np.testing.assert_array_equal(x[1], y[1])
            np.testing.assert_array_equal(x[2], y[2])
            assert [t[:2] for t in x[3]] == [t[:2] for t in y[3]]
            for (_, trunc, tx), (_, _, ty) in zip(x[3], y[3]):
                np.testing.assert_array_equal(tx, ty)
                n_trunc += trunc
                n_term += not trunc
    assert n_trunc > 0 and n_term > 0  # both episode ends were exercised


def test_info_is_split_per_env_and_final_info_is_used() -> None:
    info = {"a": np.array([1.0, 2.0]), "_a": np.array([True, False]), "nested": {"b": np.array([3, 4])}}
    assert unbatch_info(info, 2) == [{"a": 1.0, "nested": {"b": 3}}, {"nested": {"b": 4}}]

    class Flagged(gym.Wrapper):
        def step(self, action):  # type: ignore[no-untyped-def]
            obs, r, term, trunc, info = super().step(action)
            return obs, r, term, trunc, {**info, "is_success": bool(term)}

    vec = GymVectorVecEnv(
        SyncVectorEnv([lambda: Flagged(_make()) for _ in range(2)], autoreset_mode=AutoresetMode.SAME_STEP)
    )
    vec.seed(0)
    vec.reset()
    seen = False
    for _ in range(40):
        _, _, done, infos = vec.step(np.ones(2, dtype=np.int64))
        for i in np.flatnonzero(done):
            assert infos[i]["is_success"] is True  # pushing right always falls over: terminated
            assert infos[i]["TimeLimit.truncated"] is False
            seen = True
    assert seen


def test_attributes_and_ppo() -> None:
    vec = GymVectorVecEnv(SyncVectorEnv([_make for _ in range(2)]))
    assert vec.get_attr("spec")[1].id == "CartPole-v1"
    assert vec.env_is_wrapped(gym.wrappers.TimeLimit) == [True, True]
    assert len(vec.env_method("reset", seed=1)) == 2
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps >= 128
