"""Controller (8) from observations: equals -(1/2) grad phi of the core, gain modes, SB3-style predict."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs import formation_v0
from rantzer_envs.core.bounds import gain_bound_formation
from rantzer_envs.core.formation import controller_8, grad_phi
from rantzer_envs.envs.formation.physics import random_positions
from rantzer_envs.policies.analytic_formation import AnalyticFormationPolicy, formation_gain


@pytest.mark.parametrize("formation", ["paper-fig2", "paper-fig2-wide", "grid", "random"])
def test_controller_from_observations_is_minus_half_grad_phi(formation: str) -> None:
    env = formation_v0.parallel_env(formation=formation)
    spec = env.config.spec
    policy = AnalyticFormationPolicy.from_env(env, gain=2.5)
    rng = np.random.default_rng(0)
    zone = env.config.zone_radius
    active = 0
    for trial in range(5):
        # dense layouts: some pairs inside the repulsion zone, none touching
        lo, hi = spec.desired.min(axis=0), spec.desired.max(axis=0)
        arena = ((float(lo[0]) - zone, float(lo[1]) - zone), (float(hi[0]) + zone, float(hi[1]) + zone))
        q = random_positions(rng, spec.num_robots, arena, 2.2 * spec.robot_radius, 0.0)
        obs, _ = env.reset(seed=trial, options={"start": q})
        batch = np.stack([obs[a] for a in env.possible_agents])
        u = policy.velocity(batch)
        expect = -0.5 * grad_phi(
            q, spec.edge_array, spec.offset_array, 2.5, spec.repulsion, spec.robot_radius, spec.sensing_range
        )
        scale = float(np.max(np.abs(expect)))
        np.testing.assert_allclose(u, expect, rtol=1e-4, atol=1e-5 * scale)
        core8 = controller_8(q, spec.table, 2.5, spec.repulsion, spec.robot_radius, spec.sensing_range)
        np.testing.assert_allclose(u, core8, rtol=1e-4, atol=1e-5 * scale)
        d = np.linalg.norm(q[:, None] - q[None], axis=2) + np.eye(spec.num_robots) * 1e9
        active += int(np.sum(d < zone))
    assert active > 0  # the repulsive term was exercised


def test_predict_single_and_batch_agree_and_lie_in_the_action_space() -> None:
    env = formation_v0.parallel_env(formation="random", num_robots=12)
    policy = AnalyticFormationPolicy.from_env(env)
    obs, _ = env.reset(seed=3)
    batch = np.stack([obs[a] for a in env.agents])
    actions, state = policy.predict(batch)
    assert state is None and actions.shape == (12, 2) and actions.dtype == np.float32
    for k, a in enumerate(env.agents):
        single, _ = policy.predict(obs[a], deterministic=True)
        np.testing.assert_array_equal(single, actions[k])
        assert env.action_space(a).contains(single)
        assert np.linalg.norm(single) <= 1 + 1e-6
    unsaturated = policy.velocity(batch) / env.config.v_max
    small = np.linalg.norm(unsaturated, axis=1) < 1
    np.testing.assert_allclose(actions[small], unsaturated[small], rtol=1e-6)
    with pytest.raises(ValueError, match="observation"):
        policy.predict(batch[None])


def test_gain_modes() -> None:
    env = formation_v0.parallel_env(formation="hexagon")
    spec = env.config.spec
    bound = gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
    assert formation_gain(spec) == pytest.approx(1.1 * bound)
    assert formation_gain(spec, "paper", factor=3.0) == pytest.approx(3.0 * bound)
    assert AnalyticFormationPolicy.from_env(env, gain=0.7).k_f == 0.7
    assert AnalyticFormationPolicy.from_env(formation_v0.env(formation="hexagon")).k_f == pytest.approx(1.1 * bound)
    for bad, field in ((-1.0, "gain"), ("fast", "gain"), (float("inf"), "gain")):
        with pytest.raises(ValueError, match=field):
            formation_gain(spec, bad)
    with pytest.raises(ValueError, match="factor"):
        formation_gain(spec, "paper", factor=0.0)
    with pytest.raises(ValueError, match="v_max"):
        AnalyticFormationPolicy(env.layout, 1.0, spec.repulsion, spec.robot_radius, 0.0)
