"""The analytic policy on RantzerNav-v1: from local observations it is the global -grad phi of the whole scene."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rantzer_envs  # noqa: F401  (registers the ids)
from rantzer_envs.audit.flows import navigation_flow
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.core.navigation import grad_phi
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy
from rantzer_envs.scenes.presets import nav_scene

FOREST_STARTS = 50


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scene": "forest", "max_obstacles": 6},
        {"random_scenes": {"num_obstacles": 2000, "half_size": 50}},
        {"random_scenes": {"num_obstacles": 12, "robot_radius": 0.2}, "max_obstacles": 4},
    ],
)
def test_velocity_from_v1_observations_is_the_global_gradient_along_rollouts(kwargs: dict) -> None:
    env = gym.make("RantzerNav-v1", **kwargs)
    obs, _ = env.reset(seed=11)
    base = env.unwrapped
    policy = AnalyticNavPolicy.for_env(env, "paper", integrator="euler")
    scene = base.scene
    checked = 0
    for _ in range(150):
        q = base.position
        want = -grad_phi(q, np.asarray(scene.goal), policy.k_a, scene.centers, scene.inflated_radii, scene.repulsion)
        got = policy.velocity(obs)
        # observations are float32: offsets to about 1e-6 relative
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4 * (1.0 + np.linalg.norm(want)))
        checked += 1
        obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        if terminated or truncated:
            break
    assert checked > 10


def test_a_table_policy_refuses_a_lidar_observation_of_the_same_size() -> None:
    lidar = gym.make("RantzerNav-v1", observation_mode="lidar", num_rays=44)
    table = gym.make("RantzerNav-v1")
    assert lidar.observation_space.shape == table.observation_space.shape  # 2 + 44 == 2 + 4 * 8 + 12
    lidar.reset(seed=0)
    with pytest.raises(ValueError, match=r"layout \(AnalyticNavPolicy.*needs observation_mode='table'.*'lidar' mode"):
        AnalyticNavPolicy.for_env(lidar, "paper")


def test_forest_from_50_seeded_starts_never_collides_and_ends_as_the_flow() -> None:
    forest = nav_scene("forest").with_start(None)
    env = RantzerNavVectorEnv(num_envs=FOREST_STARTS, scene=forest, version=1, max_episode_steps=3000)
    obs, _ = env.reset(seed=0)
    starts = env.positions
    policy = AnalyticNavPolicy.for_vector_env(env, "paper")
    outcome = [""] * FOREST_STARTS
    for _ in range(3000):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        assert not info["collision"].any()
        for i in np.flatnonzero(terminated | truncated):
            if not outcome[i]:
                outcome[i] = "success" if info["is_success"][i] else "timeout"
        if all(outcome):
            break
    flow = navigation_flow(forest, float(policy.k_a[0]), starts, dt=0.1, max_steps=3000, goal_tolerance=0.1)
    want = ["success" if o == FlowOutcome.CONVERGED else "timeout" for o in flow.outcome]
    assert outcome == want
    assert outcome.count("success") >= FOREST_STARTS // 2  # the starts are far from the goal, not trivial
    assert np.linalg.norm(starts - np.asarray(forest.goal), axis=1).mean() > 20.0
