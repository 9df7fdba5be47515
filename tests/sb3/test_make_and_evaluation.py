"""VecEnv construction for the real envs, seed ranges, and the seeded episode evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.sb3.evaluation import evaluate_episodes
from rantzer_envs.sb3.make import env_file_stem, formation_preset, make_vec_env, training_env_id
from rantzer_envs.seeding import EVAL_SEED_BASE, evaluation_seeds


class GoalSeeker:
    """Heads straight for the goal (obs[0:2] is q* - q)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):  # type: ignore[no-untyped-def]
        g = np.asarray(observation)[:, :2]
        return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9), None


class Still:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):  # type: ignore[no-untyped-def]
        return np.zeros((len(observation), 2), dtype=np.float32), None


def test_specs_and_names() -> None:
    assert formation_preset("formation:square") == "square"
    # the command line: formation:PRESET is formation_v1 (the default version), formation_v0:PRESET the frozen v0
    assert training_env_id("formation:square") == training_env_id("formation_v1:square") == "formation_v1:square"
    assert training_env_id("formation_v0:square") == "formation:square"
    assert training_env_id("RantzerNav-v0") == "RantzerNav-v0"
    assert formation_preset("RantzerNav-v0") is None
    assert env_file_stem("formation:square") == "formation-square"
    with pytest.raises(ValueError, match="needs a preset"):
        formation_preset("formation:")


def test_training_seeds_stay_below_evaluation_seeds() -> None:
    with pytest.raises(ValueError, match=r"seed=999999: must be an integer in \[0, 1000000 - 2\]"):
        make_vec_env("RantzerNav-v0", 2, EVAL_SEED_BASE - 1)
    with pytest.raises(ValueError, match="seed=-1"):
        make_vec_env("RantzerNav-v0", 2, -1)
    with pytest.raises(ValueError, match="n_envs=0"):
        make_vec_env("RantzerNav-v0", 0, 0)


def test_formation_vec_env_has_one_slot_per_robot() -> None:
    venv = make_vec_env("formation:square", 2, 5)
    obs = venv.reset()
    assert venv.num_envs == 8 and obs.shape[0] == 8
    assert not np.array_equal(obs[0:4], obs[4:8])  # copies seeded 5 and 6
    venv.close()


@pytest.mark.parametrize("vec_env", ["dummy", "auto"])
def test_nav_vec_env_steps(vec_env: str) -> None:
    venv = make_vec_env("RantzerNav-v0", 3, 0, vec_env=vec_env)
    obs = venv.reset()
    obs2, rew, _, infos = venv.step(np.zeros((3, 2), dtype=np.float32))
    assert obs.shape == obs2.shape == (3, *venv.observation_space.shape)
    assert rew.shape == (3,) and len(infos) == 3
    venv.close()


def test_evaluation_is_seeded_and_rates_add_up() -> None:
    seeds = evaluation_seeds(0, 6)
    a = evaluate_episodes(GoalSeeker(), "RantzerNav-v0", seeds)
    b = evaluate_episodes(GoalSeeker(), "RantzerNav-v0", seeds)
    assert a.episodes == 6 and a.seeds == (EVAL_SEED_BASE, EVAL_SEED_BASE + 5)
    assert a.success_rate + a.collision_rate + a.stalled_rate + a.timeout_rate == pytest.approx(1.0)
    assert len(a.outcomes) == 6 and a.as_dict()["outcomes"] == list(a.outcomes)
    assert (a.success_rate, a.collision_rate, a.mean_length) == (
        b.success_rate,
        b.collision_rate,
        b.mean_length,
    )
    assert a.success_rate > 0  # heading to the goal succeeds on some random scenes
    with pytest.raises(ValueError, match="seeds"):
        evaluate_episodes(GoalSeeker(), "RantzerNav-v0", [])


def test_formation_evaluation_counts_timeouts() -> None:
    res = evaluate_episodes(Still(), "formation:square", [EVAL_SEED_BASE], env_kwargs={"max_cycles": 20})
    assert (res.success_rate, res.collision_rate, res.timeout_rate, res.mean_length) == (0.0, 0.0, 1.0, 20.0)


def test_native_vector_env_is_used_only_when_exact() -> None:
    import gymnasium as gym

    from rantzer_envs.sb3 import GymVectorVecEnv
    from rantzer_envs.sb3.make import sb3_compatible

    native = gym.make_vec("RantzerNav-v0", num_envs=2, vectorization_mode="vector_entry_point")
    exact = sb3_compatible(native)
    native.close()
    venv = make_vec_env("RantzerNav-v0", 2, 0, vec_env="auto")
    assert exact, "the native batched env supports reset_mask, so SB3 gets it exactly"
    assert isinstance(venv.venv, GymVectorVecEnv)  # type: ignore[attr-defined]
    ref = make_vec_env("RantzerNav-v0", 2, 0, vec_env="dummy")
    rng = np.random.default_rng(0)
    np.testing.assert_allclose(venv.reset(), ref.reset(), atol=1e-5)
    for _ in range(200):
        a = rng.uniform(-1, 1, size=(2, 2)).astype(np.float32)
        o1, r1, d1, _ = venv.step(a)
        o2, r2, d2, _ = ref.step(a)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(o1, o2, atol=1e-5)
        np.testing.assert_allclose(r1, r2, atol=1e-5)
