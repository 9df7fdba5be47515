"""Recorded datasets load back with Minari and equal a direct rollout of the same policy on the same seeds."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import minari
import numpy as np
import pytest
from dataset_helpers import LIMIT, TEST_ENV_ID, direct_rollout

import rantzer_envs  # noqa: F401  (registers the envs)
from rantzer_envs.datasets import record_dataset


@pytest.fixture(scope="module")
def paper_dataset(tmp_path_factory: pytest.TempPathFactory) -> Any:
    root = tmp_path_factory.mktemp("minari-module")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MINARI_DATASETS_PATH", str(root))
        record_dataset("analytic:paper", "random", 3, seed=0, env_id=TEST_ENV_ID, max_episode_steps=LIMIT)
        yield minari.load_dataset("rantzer/nav-random/analytic-paper-v0")


def test_dataset_equals_direct_rollout_on_the_same_seeds(paper_dataset: Any) -> None:
    assert paper_dataset.total_episodes == 3
    episodes = list(paper_dataset.iterate_episodes())
    assert len(episodes) == 3
    ended = []
    for k, episode in enumerate(episodes):
        ref = direct_rollout(k, LIMIT)
        assert episode.observations.dtype == np.float32
        np.testing.assert_array_equal(episode.observations, ref["observations"])
        np.testing.assert_array_equal(episode.actions, ref["actions"])
        np.testing.assert_array_equal(episode.rewards, ref["rewards"])
        np.testing.assert_array_equal(episode.terminations, ref["terminations"])
        np.testing.assert_array_equal(episode.truncations, ref["truncations"])
        for key in ("is_success", "collision", "distance"):
            np.testing.assert_array_equal(episode.infos[key], ref[key])
        ended.append((bool(episode.terminations[-1]), bool(episode.truncations[-1]), len(episode)))
    # the env's own flags: two reach the goal (terminated), the second hits the time limit (truncated)
    assert ended == [(True, False, 123), (False, True, LIMIT), (True, False, 130)]


def test_terminations_and_truncations_follow_the_env(paper_dataset: Any) -> None:
    for episode in paper_dataset.iterate_episodes():
        assert not episode.terminations[:-1].any() and not episode.truncations[:-1].any()
        done = bool(episode.infos["is_success"][-1] or episode.infos["collision"][-1])
        assert bool(episode.terminations[-1]) == done
        assert bool(episode.truncations[-1]) == (not done and len(episode) == LIMIT)


def test_recover_environment_gives_the_recorded_spec(paper_dataset: Any) -> None:
    expected = gym.make(TEST_ENV_ID, max_episode_steps=LIMIT).spec
    env = paper_dataset.recover_environment()
    assert env.spec == expected
    assert env.spec.max_episode_steps == LIMIT
    assert paper_dataset.recover_environment(eval_env=True).spec == expected
    # the recovered env replays episode 0 exactly
    episode = next(iter(paper_dataset.iterate_episodes()))
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs, episode.observations[0])
    for t, action in enumerate(episode.actions[:20]):
        np.testing.assert_array_equal(env.step(action)[0], episode.observations[t + 1])


def test_metadata_carries_policy_suite_seeds_and_gains(paper_dataset: Any) -> None:
    meta = paper_dataset.storage.metadata
    info = meta["rantzer"]
    assert meta["dataset_id"] == "rantzer/nav-random/analytic-paper-v0"
    assert meta["algorithm_name"] == "analytic:paper"
    assert (info["policy"], info["suite"], info["env_id"], info["observation"]) == (
        "analytic:paper",
        "random",
        TEST_ENV_ID,
        "table",
    )
    assert info["seeds"] == [0, 1, 2]
    assert info["outcomes"] == ["success", "timeout", "success"]
    assert info["steps"] == [123, LIMIT, 130]
    assert info["gains"] == pytest.approx([direct_rollout(s, 1)["gain"] for s in range(3)], rel=1e-12)
    seeds = [e.seed if hasattr(e, "seed") else None for e in paper_dataset.iterate_episodes()]
    stored = list(paper_dataset.storage.get_episode_metadata(range(3)))
    assert [m["seed"] for m in stored] == [0, 1, 2] or seeds == [0, 1, 2]
    assert [m["outcome"] for m in stored] == info["outcomes"]
    assert [m["gain"] for m in stored] == pytest.approx(info["gains"])


def test_zero_policy_is_truncated_at_the_limit() -> None:
    dataset = record_dataset("zero", "random", 2, seed=5, env_id=TEST_ENV_ID, max_episode_steps=12)
    for episode in dataset.iterate_episodes():
        assert len(episode) == 12
        assert not episode.terminations.any()
        assert episode.truncations.tolist() == [False] * 11 + [True]
        np.testing.assert_array_equal(episode.actions, np.zeros((12, 2), dtype=np.float32))
    assert dataset.storage.metadata["rantzer"]["gains"] == [None, None]


def test_lidar_dataset_records_lidar_while_the_policy_acts_on_the_table() -> None:
    dataset = record_dataset(
        "analytic:paper", "random", 1, seed=1, env_id=TEST_ENV_ID, observation="lidar", max_episode_steps=LIMIT
    )
    lidar_env = gym.make(TEST_ENV_ID, max_episode_steps=LIMIT, observation_mode="lidar")
    assert dataset.observation_space == lidar_env.observation_space
    assert dataset.recover_environment().spec == lidar_env.spec
    episode = next(iter(dataset.iterate_episodes()))
    ref = direct_rollout(1, LIMIT, observation_mode="lidar")
    np.testing.assert_array_equal(episode.observations, ref["observations"])
    np.testing.assert_array_equal(episode.actions, ref["actions"])
    assert dataset.storage.metadata["rantzer"]["observation"] == "lidar"


def test_paper_suite_records_the_named_scenes_by_reset_option() -> None:
    dataset = record_dataset("random", "paper", 1, env_id=TEST_ENV_ID, max_episode_steps=5)
    info = dataset.storage.metadata["rantzer"]
    assert dataset.total_episodes == 3
    assert [o["scene"] for o in info["options"]] == ["paper-fig1", "paper-fig1-narrow", "gap-trap"]
    env = dataset.recover_environment()
    for episode, options, seed in zip(dataset.iterate_episodes(), info["options"], info["seeds"]):
        obs, _ = env.reset(seed=seed, options=options)
        np.testing.assert_array_equal(obs, episode.observations[0])


def test_random_policy_is_seeded_per_episode() -> None:
    a = record_dataset("random", "random", 2, seed=3, env_id=TEST_ENV_ID, max_episode_steps=8, dataset_id="tt/a-v0")
    b = record_dataset("random", "random", 2, seed=3, env_id=TEST_ENV_ID, max_episode_steps=8, dataset_id="tt/b-v0")
    for ea, eb in zip(a.iterate_episodes(), b.iterate_episodes()):
        np.testing.assert_array_equal(ea.actions, eb.actions)
        assert np.abs(ea.actions).max() > 0.0
