"""Recording with action noise: the env is stepped with perturbed actions, the policy's own are the labels."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from dataset_helpers import TEST_ENV_ID

import rantzer_envs  # noqa: F401  (registers the envs)
from rantzer_envs.datasets import record_dataset
from rantzer_envs.datasets.noise import EXPERT_ACTION
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy

SIGMA = 0.3
LIMIT = 40


def test_noisy_dataset_steps_perturbed_actions_and_labels_the_policys_own() -> None:
    dataset = record_dataset(
        "analytic:paper", "random", 2, seed=4, env_id=TEST_ENV_ID, max_episode_steps=LIMIT, action_noise=SIGMA
    )
    assert dataset.storage.metadata["rantzer"]["action_noise"] == SIGMA
    env = dataset.recover_environment()
    assert env.spec == gym.make(TEST_ENV_ID, max_episode_steps=LIMIT).spec  # no wrapper in the recorded spec
    for seed, episode in zip((4, 5), dataset.iterate_episodes()):
        labels = episode.infos[EXPERT_ACTION]
        assert labels.shape == (len(episode) + 1, 2) and np.isnan(labels[0]).all()
        # the label at t + 1 is the policy's action on observation t (of the perturbed trajectory)
        obs, _ = env.reset(seed=seed)
        policy = AnalyticNavPolicy.for_env(env, "paper")
        for t, action in enumerate(episode.actions):
            np.testing.assert_array_equal(obs, episode.observations[t])
            np.testing.assert_array_equal(np.asarray(policy.predict(obs)[0], dtype=np.float32), labels[t + 1])
            obs = env.step(action)[0]  # the recorded actions are the ones the env was stepped with
        noise = episode.actions - labels[1:]
        assert np.abs(episode.actions).max() <= 1.0
        assert 0.5 * SIGMA < float(np.std(noise)) < 1.5 * SIGMA


def test_noise_is_seeded_by_the_episode() -> None:
    kw = {"env_id": TEST_ENV_ID, "max_episode_steps": 10, "action_noise": 0.1}
    a = record_dataset("analytic:paper", "random", 2, seed=7, dataset_id="tt/a-v0", **kw)
    b = record_dataset("analytic:paper", "random", 2, seed=7, dataset_id="tt/b-v0", **kw)
    for ea, eb in zip(a.iterate_episodes(), b.iterate_episodes()):
        np.testing.assert_array_equal(ea.actions, eb.actions)


def test_clean_dataset_has_no_labels() -> None:
    dataset = record_dataset("zero", "random", 1, env_id=TEST_ENV_ID, max_episode_steps=3)
    assert EXPERT_ACTION not in next(iter(dataset.iterate_episodes())).infos
    assert dataset.storage.metadata["rantzer"]["action_noise"] == 0.0


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan"), "0.2", True])
def test_bad_action_noise_is_refused_by_name(bad: object) -> None:
    with pytest.raises(ValueError, match="action_noise="):
        record_dataset("zero", "random", 1, env_id=TEST_ENV_ID, action_noise=bad)  # type: ignore[arg-type]
