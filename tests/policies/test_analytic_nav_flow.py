"""AnalyticNavPolicy's sampled-data integrators: "flow" (the held action travels the flow) and "euler"."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from nav_reference import core_velocity, run

from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.policies.analytic_nav import DEFAULT_DT, AnalyticNavPolicy
from rantzer_envs.scenes import paper_fig1

#: Random scenes of the no-collision test (seeds from 1_000_000) and its success floor. Measured with the flow
#: integrator on the first 1000 rows: 987 successes (13 stalled in traps) on the episode sampler's scenes, 989 on
#: the former sampler's; on the first 300, 294 and 298; none collides. The first 100 alone gave 94 and 100, so
#: 100 episodes with a floor of 98 tested the seeds' luck: 300 episodes, floor 97 %.
RANDOM_EPISODES = 300
FLOW_SUCCESS_FLOOR = 0.97


def first_outcomes(env: RantzerNavVectorEnv, policy: AnalyticNavPolicy, steps: int) -> list[str]:
    """The outcome of every row's first episode (later, auto-reset episodes are ignored)."""
    obs, _ = env.reset(seed=1_000_000)
    policy.bind_rows([env.scene_at(i) for i in range(env.num_envs)], "paper")
    outcome = [""] * env.num_envs
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        for i in np.flatnonzero(terminated | truncated):
            if not outcome[i]:
                success, collision = info["is_success"][i], info["collision"][i]
                outcome[i] = "success" if success else "collision" if collision else "timeout"
        if all(outcome):
            break
    return [o or "timeout" for o in outcome]


def test_figure_1_at_the_default_dt() -> None:
    """dt = 0.1 and gaps of 0.1: the flow action reaches the goal at k_a = 0.2 and stalls at 0.02."""
    env = gym.make("RantzerNav-v0", scene="paper-fig1", max_episode_steps=1500)
    assert env.unwrapped.config.dt == 0.1
    policy = AnalyticNavPolicy.for_env(env, 0.2)
    assert policy.integrator == "flow" and policy.dt == 0.1
    info, _, steps = run(env, policy, 1500)
    assert info["is_success"] and not info["collision"] and steps < 300
    policy = AnalyticNavPolicy.for_env(env, 0.02)
    info, obs, steps = run(env, policy, 1500)
    assert not info["is_success"] and not info["collision"] and steps == 1500
    assert np.linalg.norm(policy.velocity(obs)) < 1e-5  # stalled at the spurious minimum
    q = env.unwrapped.position
    assert 0.0 < q[0] < 1.1 and -1.0 < q[1] < 0.0  # below the gap between the middle and right obstacles
    # the explicit Euler action overshoots into an obstacle at the same dt: a discretisation artifact
    info, _, _ = run(env, AnalyticNavPolicy.for_env(env, 0.2, integrator="euler"), 1500)
    assert info["collision"]


def test_no_collision_on_random_scenes() -> None:
    env = RantzerNavVectorEnv(num_envs=RANDOM_EPISODES, max_episode_steps=1000)
    env.reset(seed=1_000_000)
    flow = first_outcomes(env, AnalyticNavPolicy.for_vector_env(env, "paper"), 1000)
    assert flow.count("collision") == 0
    assert flow.count("success") >= FLOW_SUCCESS_FLOOR * RANDOM_EPISODES, flow  # the rest stall in traps
    euler = first_outcomes(env, AnalyticNavPolicy.for_vector_env(env, "paper", integrator="euler"), 1000)
    assert euler.count("collision") >= 5  # what "flow" removes (measured: 27 of 200 at seeds 1_000_000+)


def test_batched_and_single_predict_agree_with_flow() -> None:
    env = RantzerNavVectorEnv(num_envs=24, random_scenes={"robot_radius": 0.05})
    obs, _ = env.reset(seed=4)
    policy = AnalyticNavPolicy.for_vector_env(env, 0.3)
    rng = np.random.default_rng(1)
    compared = unsaturated = 0
    for step in range(60):
        actions, _ = policy.predict(obs)
        if step % 6 == 0:
            for i in range(env.num_envs):
                row = AnalyticNavPolicy(env.layout, policy.repulsion, float(policy.k_a[i]), 1.0, dt=0.1)
                single, _ = row.predict(obs[i])
                assert single.shape == (2,) and single.dtype == np.float32
                # to the bit: a row's action does not depend on the batch (the benchmark relies on it)
                np.testing.assert_array_equal(single, actions[i])
                compared += 1
                unsaturated += int(np.linalg.norm(single) < 0.99)
            for c in range(0, env.num_envs, 5):  # and chunks of rows
                chunk = AnalyticNavPolicy(env.layout, policy.repulsion, policy.k_a[c : c + 5], 1.0, dt=0.1)
                np.testing.assert_array_equal(chunk.predict(obs[c : c + 5])[0], actions[c : c + 5])
        # half the rows follow the policy, half move at random (to visit more of the scenes)
        noise = rng.uniform(-1, 1, actions.shape).astype(np.float32)
        obs, *_ = env.step(np.where(np.arange(env.num_envs)[:, None] % 2 == 0, actions, noise))
    assert compared == 240 and unsaturated > 10


def test_euler_is_the_sampled_gradient() -> None:
    """``"euler"`` is unchanged: a = sat(-grad phi / v_max) from the core's grad_phi at the robot."""
    env = RantzerNavVectorEnv(num_envs=32, v_max=0.5, random_scenes={"robot_radius": 0.1})
    obs, _ = env.reset(seed=9)
    gains = np.random.default_rng(2).uniform(0.02, 1.0, 32)
    policy = AnalyticNavPolicy(env.layout, env.scene_at(0).repulsion, gains, 0.5, integrator="euler")
    rng = np.random.default_rng(3)
    for _ in range(20):
        obs, *_ = env.step(rng.uniform(-1, 1, (32, 2)).astype(np.float32))
        actions, _ = policy.predict(obs)
        fields = env.layout.decode(obs)
        for i in range(32):
            u = core_velocity(fields, i, gains[i], policy.repulsion)
            a = u / 0.5
            a = a / max(1.0, float(np.linalg.norm(a)))
            np.testing.assert_allclose(actions[i], a, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize(("dt", "v_max"), [(0.1, 1.0), (0.05, 0.5)])
def test_the_held_action_travels_the_flow_displacement(dt: float, v_max: float) -> None:
    """Stepping the env with the action moves the robot by exactly :meth:`displacement` (at most v_max dt)."""
    env = RantzerNavEnv(scene="paper-fig1", dt=dt, v_max=v_max)
    obs, _ = env.reset(seed=0)
    policy = AnalyticNavPolicy.for_env(env, 0.2)
    assert policy.dt == dt and policy.v_max == v_max
    moves = []
    for _ in range(120):
        s = policy.displacement(obs)
        np.testing.assert_allclose(policy.predict(obs)[0] * v_max * dt, s, rtol=1e-6, atol=1e-8)
        before = env.position
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        assert not info["collision"]
        np.testing.assert_allclose(env.position - before, s, rtol=1e-5, atol=1e-7)
        moves.append(np.linalg.norm(s))
        if terminated:
            break
    assert max(moves) <= v_max * dt * (1 + 1e-6) and min(moves) < 0.5 * v_max * dt


def test_dt_comes_from_the_env_and_defaults_to_the_env_default() -> None:
    assert DEFAULT_DT == NavConfig.from_kwargs().dt
    single = gym.make("RantzerNav-v0", scene="paper-fig1", dt=0.05)
    single.reset(seed=0)
    assert AnalyticNavPolicy.for_env(single, 0.2).dt == 0.05
    vector = RantzerNavVectorEnv(num_envs=3, dt=0.07)
    vector.reset(seed=0)
    policy = AnalyticNavPolicy.for_vector_env(vector, "paper", integrator="euler", substeps=3)
    assert policy.dt == 0.07 and policy.integrator == "euler" and policy.substeps == 3
    scene_policy = AnalyticNavPolicy.for_scene(paper_fig1(), single.unwrapped.layout, 0.2, v_max=2.0, dt=0.2)
    assert (scene_policy.v_max, scene_policy.dt, scene_policy.integrator) == (2.0, 0.2, "flow")


def test_touching_rows_get_zero_and_bad_arguments_raise() -> None:
    env = RantzerNavEnv(scene="paper-fig1")
    obs, _ = env.reset(seed=0)
    policy = AnalyticNavPolicy.for_env(env, 0.2)
    touching = obs.copy()
    assert not np.any(env.layout.decode(obs)["obstacle_valid"])  # the start senses nothing
    touching[2:6] = [0.5, 0.0, 0.5, 1.0]  # an obstacle of inflated radius 0.5 at distance 0.5: touching
    for integrator in ("flow", "euler"):
        policy.integrator = integrator
        actions, _ = policy.predict(np.stack([obs, touching]))
        assert np.all(actions[1] == 0.0) and np.linalg.norm(actions[0]) > 0.5
    with pytest.raises(ValueError, match="obs"):
        policy.predict(np.full_like(obs, np.nan))
    for kwargs, match in (
        ({"integrator": "rk4"}, "integrator"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": True}, "substeps"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("inf")}, "dt"),
    ):
        with pytest.raises(ValueError, match=match):
            AnalyticNavPolicy(env.layout, paper_fig1().repulsion, 0.2, 1.0, **kwargs)
