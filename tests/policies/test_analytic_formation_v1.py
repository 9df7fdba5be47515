"""formation_v1's analytic policy: -(1/2) grad phi_G from the observations, and no collision on seeded goal episodes."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs import formation_v1
from rantzer_envs.core.formation import grad_phi_goal
from rantzer_envs.policies.analytic_formation import AnalyticFormationV1Policy


def test_velocity_is_minus_half_the_gradient_of_phi_goal() -> None:
    env = formation_v1.batched_env(3, formation="random", num_robots=6, shape="random", task="goal", obstacles=20)
    obs, _ = env.reset(seed=5)
    policy = AnalyticFormationV1Policy.from_env(env, attraction_cap=None)
    for _ in range(150):  # into the field: some robots within obstacle zones and each other's
        obs, *_ = env.step(policy(obs))
    u = policy.velocity(obs)
    spec = env.config.spec
    f = env.layout.decode(obs)
    beta_o = np.einsum("...i,...i->...", f["obstacles"], f["obstacles"]) - f["obstacle_radius"] ** 2
    beta_r = np.einsum("...i,...i->...", f["robots"], f["robots"]) - 4 * spec.robot_radius**2
    assert (f["obstacles_valid"] & (beta_o < spec.repulsion.d)).any()  # repulsion is active: the test has teeth
    assert (f["robots_valid"] & (beta_r < spec.repulsion.d)).any()
    for b in range(3):
        edges = np.array(env.edges_of(b))
        q, desired = env.positions[b], env.desired[b]
        offsets = desired[edges[:, 0]] - desired[edges[:, 1]]
        ob = env.obstacles[b]
        grad = grad_phi_goal(
            q, edges, offsets, policy.k_f, spec.repulsion, spec.robot_radius, spec.sensing_range, desired,
            env.goals[b], policy.k_g, ob[:, 0:2], ob[:, 2] + spec.robot_radius,
        )  # fmt: skip
        scale = 1.0 + np.abs(grad).max()
        assert np.allclose(u[b], -0.5 * grad, rtol=1e-4, atol=1e-5 * scale)


def test_no_collision_on_seeded_goal_episodes() -> None:
    b = 12
    env = formation_v1.batched_env(
        b, autoreset=False, formation="random", num_robots=6, shape="random", task="goal", obstacles=20
    )
    policy = AnalyticFormationV1Policy.from_env(env)
    obs, _ = env.reset(seed=100)
    done = np.zeros(b, dtype=bool)
    success = np.zeros(b, dtype=bool)
    for _ in range(env.config.max_cycles):
        obs, _, term, trunc, info = env.step(policy(obs))
        assert not info["collision"][~done].any()
        success |= info["is_success"] & ~done
        done |= term | trunc
        if done.all():
            break
    assert done.all() and success.sum() >= b // 2


def test_needs_table_observations() -> None:
    env = formation_v1.parallel_env(formation="square", observation="lidar")
    with pytest.raises(ValueError, match="observation='table'"):
        AnalyticFormationV1Policy.from_env(env)
