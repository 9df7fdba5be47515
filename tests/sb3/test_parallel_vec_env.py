"""ParallelEnvVecEnv against SB3's VecEnv contract, on a tiny two-agent team env."""

from __future__ import annotations

import numpy as np
import pytest
from sb3_toy_envs import LineTeamEnv
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from rantzer_envs.sb3 import ParallelEnvVecEnv


def _vec(n_copies: int = 3, seed: int | None = 11, **kw: object) -> ParallelEnvVecEnv:
    return ParallelEnvVecEnv(lambda: LineTeamEnv(**kw), n_copies=n_copies, seed=seed)  # type: ignore[arg-type]


def test_slots_spaces_and_shapes() -> None:
    vec = _vec(n_copies=3)
    assert isinstance(vec, VecEnv)
    assert vec.num_envs == 6
    obs = vec.reset()
    assert obs.shape == (6, 2) and obs.dtype == np.float32
    obs, rew, done, infos = vec.step(np.zeros((6, 1), dtype=np.float32))
    assert obs.shape == (6, 2) and rew.shape == (6,) and rew.dtype == np.float32
    assert done.shape == (6,) and done.dtype == bool and len(infos) == 6
    assert infos[3]["t"] == 1


def test_each_copy_seeded_with_seed_plus_k() -> None:
    vec = _vec(n_copies=3, seed=None)
    assert vec.seed(100) == [100, 100, 101, 101, 102, 102]
    obs = vec.reset()
    for k in range(3):
        ref, _ = LineTeamEnv().reset(seed=100 + k)
        np.testing.assert_array_equal(obs[2 * k : 2 * k + 2], np.stack([ref["agent_0"], ref["agent_1"]]))
    assert not np.array_equal(obs[0:2], obs[2:4])
    vec.seed(100)
    np.testing.assert_array_equal(vec.reset(), obs)
    # seeds are used once: a later reset continues each copy's own stream
    assert not np.array_equal(vec.reset(), obs)


def test_truncation_is_not_termination_and_keeps_terminal_observation() -> None:
    vec = _vec(n_copies=2, max_steps=5)
    vec.reset()
    for step in range(5):
        obs, _, done, infos = vec.step(np.zeros((4, 1), dtype=np.float32))
        if step < 4:
            assert not done.any()
    assert done.all()
    for i in range(4):
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["terminal_observation"][1] == pytest.approx(1.0)  # t / max_steps at the end
    np.testing.assert_array_equal(obs[:, 1], 0.0)  # autoreset: first obs of the next episode
    assert all(vec.reset_infos[i] == {"reset": True} for i in range(4))


def test_termination_flags() -> None:
    vec = _vec(n_copies=2, max_steps=50)
    vec.reset()
    for _ in range(20):
        _, _, done, infos = vec.step(np.ones((4, 1), dtype=np.float32))
        if done.any():
            break
    assert done.any()
    for i in np.flatnonzero(done):
        assert infos[i]["TimeLimit.truncated"] is False
        assert infos[i]["is_success"] is True
        assert infos[i]["terminal_observation"][0] > 0.5 - 0.1 - 0.4  # agents moved right
    # both agents of a copy end together
    assert done.reshape(2, 2).all(axis=1).tolist() == done.reshape(2, 2).any(axis=1).tolist()


def test_agents_ending_separately_is_an_error() -> None:
    vec = _vec(n_copies=1, split_end=True)
    vec.reset()
    with pytest.raises(RuntimeError, match="end together"):
        vec.step(np.zeros((2, 1), dtype=np.float32))


def test_attribute_access_and_options() -> None:
    vec = _vec(n_copies=2)
    assert vec.get_attr("max_steps") == [12, 12, 12, 12]
    vec.set_attr("max_steps", 3, indices=[2])
    assert vec.get_attr("max_steps") == [12, 12, 3, 3]
    assert vec.env_method("observation_space", "agent_0", indices=[0, 1])[0].shape == (2,)
    before = vec.get_attr("n_resets")
    vec.env_method("reset", indices=[2, 3])  # one call for copy 1, not two
    assert vec.get_attr("n_resets") == [before[0], before[1], before[2] + 1, before[3] + 1]
    vec.set_options({"x0": 0.25})
    np.testing.assert_allclose(vec.reset()[:, 0], 0.25)
    assert vec.env_is_wrapped(LineTeamEnv) == [True] * 4


def test_invalid_arguments() -> None:
    with pytest.raises(ValueError, match="n_copies"):
        ParallelEnvVecEnv(LineTeamEnv, n_copies=0)
    env = LineTeamEnv()
    with pytest.raises(ValueError, match="same env instance"):
        ParallelEnvVecEnv(lambda: env, n_copies=2)
    vec = _vec(n_copies=1)
    with pytest.raises(ValueError, match="actions"):
        vec.step(np.zeros((3, 1), dtype=np.float32))


def test_ppo_learns_through_the_adapter() -> None:
    vec = VecNormalize(VecMonitor(_vec(n_copies=2, max_steps=8)))
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=32, n_epochs=1, seed=3, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    assert len(model.ep_info_buffer) > 0  # VecMonitor saw whole episodes
    action, _ = model.predict(vec.reset(), deterministic=True)
    assert action.shape == (4, 1)
