"""BatchedFormationVecEnv (one batched formation_v1) equals ParallelEnvVecEnv over parallel_env copies."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from rantzer_envs import formation_v1
from rantzer_envs.sb3 import BatchedFormationVecEnv, ParallelEnvVecEnv

#: Contacts (a dense field, a tight arena) and endings of both kinds within a short run.
KW = {"formation": "square", "obstacles": {"num_obstacles": 12, "half_size": 2.5}, "max_cycles": 20}
#: Random actions drifting towards +x: the robots reach obstacles and the wall within an episode.
DRIFT = np.array([1.0, 0.3], dtype=np.float32)


def test_slots_equal_the_loop_over_parallel_env_copies() -> None:
    batched = BatchedFormationVecEnv(n_copies=3, seed=5, **KW)
    loop = ParallelEnvVecEnv(lambda: formation_v1.parallel_env(**KW), n_copies=3, seed=5)
    assert isinstance(batched, VecEnv) and batched.num_envs == loop.num_envs == 12
    assert batched.observation_space == loop.observation_space and batched.action_space == loop.action_space
    assert batched.seed(5) == loop.seed(5)
    np.testing.assert_array_equal(batched.reset(), loop.reset())
    rng = np.random.default_rng(0)
    ends = collisions = 0
    for _ in range(60):
        actions = rng.uniform(-1.0, 1.0, size=(12, 2)).astype(np.float32) + DRIFT
        obs_b, rew_b, done_b, info_b = batched.step(actions)
        obs_l, rew_l, done_l, info_l = loop.step(actions)
        np.testing.assert_array_equal(obs_b, obs_l)
        np.testing.assert_allclose(rew_b, rew_l, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(done_b, done_l)
        collisions += sum(bool(info.get("collision")) for info in info_l)
        for i in np.flatnonzero(done_b):
            ends += 1
            np.testing.assert_array_equal(info_b[i]["terminal_observation"], info_l[i]["terminal_observation"])
            assert info_b[i]["TimeLimit.truncated"] == info_l[i]["TimeLimit.truncated"]
            assert info_b[i]["is_success"] == info_l[i]["is_success"]
    assert ends == 36 and collisions > 0  # every copy truncated 3 times; robots were held back


def test_a_ppo_update_runs_on_the_batched_slots() -> None:
    venv = VecMonitor(BatchedFormationVecEnv(n_copies=4, seed=0, formation="square", obstacles=4, max_cycles=20))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=2 * 32 * 16)
    assert model.num_timesteps == 2 * 32 * 16
    assert len(model.ep_info_buffer) >= 16  # 4 copies x 4 robots, episodes of 20 steps within 64 steps


def test_attribute_access_and_bad_input() -> None:
    venv = BatchedFormationVecEnv(n_copies=2, seed=0, formation="square")
    assert venv.get_attr("num_agents") == [4] * 8
    assert venv.env_method("state")[0].shape == (2, venv.engine.state_space.shape[0])
    assert venv.env_is_wrapped(VecMonitor) == [False] * 8
    venv.set_attr("autoreset", False)
    assert venv.engine.autoreset is False
    with pytest.raises(ValueError, match="n_copies"):
        BatchedFormationVecEnv(n_copies=0)
    venv.reset()
    with pytest.raises(ValueError, match="num_envs=8"):
        venv.step(np.zeros((3, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="actions"):
        venv.step(np.full((8, 2), np.nan, dtype=np.float32))


def test_make_vec_env_and_the_v1_evaluation() -> None:
    from rantzer_envs.sb3.evaluation import evaluate_episodes
    from rantzer_envs.sb3.formation_v1_eval import seed_rows
    from rantzer_envs.sb3.make import env_file_stem, formation_v1_preset, make_vec_env

    assert formation_v1_preset("formation_v1:square") == "square" and formation_v1_preset("formation:square") is None
    assert env_file_stem("formation_v1:square") == "formation_v1-square"
    with pytest.raises(ValueError, match="needs a preset"):
        formation_v1_preset("formation_v1:")
    venv = make_vec_env("formation_v1:square", 3, 10, env_kwargs={"obstacles": 4, "max_cycles": 30})
    assert isinstance(venv, VecMonitor) and isinstance(venv.venv, BatchedFormationVecEnv) and venv.num_envs == 12
    ref = ParallelEnvVecEnv(lambda: formation_v1.parallel_env(formation="square", obstacles=4, max_cycles=30), 3, 10)
    np.testing.assert_array_equal(venv.reset(), ref.reset())

    class Still:
        """Zero actions: no robot moves, so no contact; every episode times out at max_cycles."""

        def predict(self, obs: np.ndarray, **kwargs: object) -> tuple[np.ndarray, None]:
            return np.zeros((len(obs), 2), dtype=np.float32), None

    seeds = [1_000_000, 1_000_001, 1_000_005]
    result = evaluate_episodes(Still(), "formation_v1:square", seeds, env_kwargs={"obstacles": 4, "max_cycles": 30})
    assert result.outcomes == ("timeout",) * 3 and result.mean_length == 30.0 and result.seeds == (1_000_000, 1_000_005)
    engine = formation_v1.batched_env(3, formation="square", obstacles=4)
    obs = seed_rows(engine, seeds)
    env = formation_v1.parallel_env(formation="square", obstacles=4)
    first, _ = env.reset(seed=1_000_005)
    np.testing.assert_array_equal(obs[2], np.stack([first[a] for a in env.possible_agents]))
