"""The analytic baseline u = -grad phi from observations: the full-scene gradient; Figure 1; gap trap."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from nav_reference import core_velocity, run

from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.navigation import grad_phi
from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy, scene_gain
from rantzer_envs.scenes import gap_trap, paper_fig1


def test_velocity_is_minus_grad_phi_of_the_whole_scene() -> None:
    """The sensing range covers every active zone, so the observation-only gradient is the full one."""
    env = RantzerNavEnv(random_scenes={"robot_radius": 0.1})
    rng = np.random.default_rng(0)
    checked = 0
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        scene = env.scene
        assert scene is not None
        policy = AnalyticNavPolicy.for_scene(scene, env.layout, 0.3)
        for _ in range(30):
            obs, _, terminated, _, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if terminated:
                break
            # The observation is float32: compare with the gradient at the float32-rounded geometry.
            q = env.position
            full = -grad_phi(q, scene.goal, 0.3, scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
            u = policy.velocity(obs)
            assert np.allclose(u, full, rtol=1e-4, atol=1e-5)
            checked += 1
    assert checked > 300


def test_predict_single_and_batched_agree_and_saturate() -> None:
    env = RantzerNavVectorEnv(num_envs=6, scene="paper-fig1")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.random.default_rng(0).uniform(-1, 1, (6, 2)).astype(np.float32))
    policy = AnalyticNavPolicy.for_vector_env(env, 0.2)
    actions, state = policy.predict(obs, state="kept", episode_start=np.ones(6, dtype=bool))
    assert state == "kept" and actions.shape == (6, 2) and actions.dtype == np.float32
    for i in range(6):  # a batch row is what a single-row policy with that row's gain computes
        row_policy = AnalyticNavPolicy(env.layout, env.scene_at(i).repulsion, float(policy.k_a[i]), 1.0)
        np.testing.assert_allclose(row_policy.predict(obs[i])[0], actions[i], rtol=1e-6, atol=1e-7)
    assert np.all(np.linalg.norm(actions, axis=1) <= 1.0 + 1e-6)
    u = policy.velocity(obs)
    far = np.linalg.norm(u, axis=1) > 1.0
    np.testing.assert_allclose(actions[far], u[far] / np.linalg.norm(u[far], axis=1, keepdims=True), atol=1e-6)


@pytest.mark.parametrize("integrator", ["flow", "euler"])
def test_figure_1_reaches_the_goal_at_0_2_and_stalls_at_0_02(integrator: str) -> None:
    """At Figure 1's dt = 0.05 both integrators reproduce it (``test_analytic_nav_flow.py``: dt = 0.1)."""
    env = gym.make("RantzerNavFig1-v0", max_episode_steps=1500)
    assert env.unwrapped.config.dt == 0.05
    info, _, steps = run(env, AnalyticNavPolicy.for_env(env, 0.2, integrator=integrator), 1500)  # type: ignore[arg-type]
    assert info["is_success"] and not info["collision"] and steps < 1000
    policy = AnalyticNavPolicy.for_env(env, 0.02, integrator=integrator)  # type: ignore[arg-type]
    info, obs, steps = run(env, policy, 1500)
    assert not info["is_success"] and not info["collision"] and steps == 1500
    assert np.linalg.norm(policy.velocity(obs)) < 1e-5  # stalled at a spurious minimum
    q = env.unwrapped.position
    assert 0.0 < q[0] < 1.1 and -1.0 < q[1] < 0.0  # below the gap between the middle and right obstacles


def test_gap_trap_stalls_at_twice_the_paper_bound() -> None:
    scene = gap_trap()
    bound = gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)
    assert bound == pytest.approx(0.1407, abs=1e-4)
    env = gym.make("RantzerNav-v0", scene="gap-trap")
    policy = AnalyticNavPolicy.for_env(env, 2 * bound)
    info, obs, steps = run(env, policy, 1000)
    assert steps == 1000 and not info["is_success"] and not info["collision"]
    assert np.linalg.norm(policy.velocity(obs)) < 1e-4
    assert env.unwrapped.position[1] > 0.0  # trapped above the gap, the goal is below


def test_paper_gain_mode_is_factor_times_m_m1() -> None:
    scene = paper_fig1()
    bound = gain_bound_single(scene.repulsion, scene.radii)
    assert scene_gain(scene, "paper") == pytest.approx(1.1 * bound)
    assert scene_gain(scene, "paper", factor=2.0) == pytest.approx(2.0 * bound)
    assert bound == pytest.approx(0.051, abs=5e-4)


def test_safe_gain_mode_escapes_the_gap_trap() -> None:
    env = gym.make("RantzerNav-v0", scene="gap-trap", dt=0.05)
    env.reset(seed=0)
    policy = AnalyticNavPolicy.for_env(env, "safe")
    bound = gain_bound_single(gap_trap().repulsion, gap_trap().radii)
    assert float(policy.k_a) > 2 * bound
    info, _, _ = run(env, policy, 1000)
    assert info["is_success"] and not info["collision"]


def test_per_row_binding_follows_autoreset_scenes() -> None:
    env = RantzerNavVectorEnv(num_envs=4, version=0)  # v0: 34 floats per observation
    env.reset(seed=0)
    policy = AnalyticNavPolicy.for_vector_env(env, "paper")
    expected = [scene_gain(env.scene_at(i), "paper") for i in range(4)]
    np.testing.assert_allclose(policy.k_a, expected)
    assert len(set(np.round(expected, 12))) > 1  # M m1 differs between random scenes
    policy.bind_rows([env.scene_at(2)], "paper", factor=3.0, rows=[2])
    assert policy.k_a[2] == pytest.approx(3.0 * gain_bound_single(env.scene_at(2).repulsion, env.scene_at(2).radii))
    with pytest.raises(ValueError, match="rows"):
        policy.predict(np.zeros((3, 34), dtype=np.float32))


@pytest.mark.parametrize(
    ("gain", "match"),
    [(0.0, "gain"), (-1.0, "gain"), (float("nan"), "gain"), ("fast", "gain"), (True, "gain")],
)
def test_bad_gains_raise(gain: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        scene_gain(paper_fig1(), gain)  # type: ignore[arg-type]


def test_bad_observations_and_layouts_raise() -> None:
    env = RantzerNavEnv(scene="paper-fig1")
    policy = AnalyticNavPolicy.for_scene(paper_fig1(), env.layout, 0.2)
    with pytest.raises(ValueError, match="obs"):
        policy.predict(np.zeros(10, dtype=np.float32))
    lidar = RantzerNavEnv(observation_mode="lidar")
    with pytest.raises(ValueError, match="layout"):
        AnalyticNavPolicy(lidar.layout, paper_fig1().repulsion, 0.2, 1.0)
    with pytest.raises(ValueError, match="repulsion"):
        policy.bind_scene(gap_trap(), 0.2)


def test_batched_velocity_equals_the_core_gradient_row_by_row() -> None:
    env = RantzerNavVectorEnv(num_envs=64, random_scenes={"robot_radius": 0.05})
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    gains = rng.uniform(0.01, 2.0, 64)
    policy = AnalyticNavPolicy(env.layout, env.scene_at(0).repulsion, gains, 1.0)
    for _ in range(40):
        obs, *_ = env.step(rng.uniform(-1, 1, (64, 2)).astype(np.float32))
        batched = policy.velocity(obs)
        fields = env.layout.decode(obs)
        for i in range(64):
            core = core_velocity(fields, i, gains[i], policy.repulsion)
            np.testing.assert_allclose(batched[i], core, rtol=1e-12, atol=1e-14)
