"""Paper Figure 2 (and every generic preset) through the env: controller (8), paper gain, no collision."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs import formation_v0
from rantzer_envs.core.bounds import gain_bound_formation
from rantzer_envs.policies.analytic_formation import AnalyticFormationPolicy


def _closed_loop(
    formation: str, start: str, seed: int, tolerance: float = 0.02, max_cycles: int | None = None
) -> tuple[bool, bool, float, float, int]:
    """Policy from observations: success, any collision, min distance / 2 r_a, max edge error / L, steps."""
    env = formation_v0.parallel_env(
        formation=formation, start=start, success_tolerance=tolerance, max_cycles=max_cycles
    )
    spec = env.config.spec
    policy = AnalyticFormationPolicy.from_env(env, gain="paper")
    assert policy.k_f == pytest.approx(1.1 * gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees))
    obs, _ = env.reset(seed=seed)
    min_ratio = np.inf
    collided = success = False
    steps = 0
    while env.agents:
        actions, _ = policy.predict(np.stack([obs[a] for a in env.agents]))
        obs, _, _, _, infos = env.step(dict(zip(env.agents, actions)))
        steps += 1
        q = env.q
        d = np.linalg.norm(q[:, None] - q[None], axis=2) + np.eye(spec.num_robots) * 1e9
        min_ratio = min(min_ratio, float(d.min()) / (2 * spec.robot_radius))
        first = infos[env.possible_agents[0]]
        collided |= bool(first["collision"])
        success = bool(first["is_success"])
    return success, collided, min_ratio, float(env.edge_errors().max()) / env.config.length_scale, steps


@pytest.mark.parametrize("formation", ["paper-fig2", "paper-fig2-wide"])
def test_figure_2_reaches_phi_from_the_paper_start_without_collision(formation: str) -> None:
    success, collided, min_ratio, err, steps = _closed_loop(formation, "spec", 0)
    assert not collided
    assert min_ratio > 1.0
    assert success and err < 0.02
    assert steps < formation_v0.parallel_env(formation=formation).config.max_cycles
    # and it keeps converging to Phi: every edge error below 0.1% of the side
    success, collided, min_ratio, err, _ = _closed_loop(formation, "spec", 0, tolerance=1e-3, max_cycles=5000)
    assert success and not collided and min_ratio > 1.0 and err < 1e-3


@pytest.mark.parametrize("formation", ["paper-fig2", "paper-fig2-wide"])
def test_figure_2_from_random_starts(formation: str) -> None:
    for seed in range(3):
        success, collided, min_ratio, err, _ = _closed_loop(formation, "random", seed)
        assert success and not collided and min_ratio > 1.0 and err < 0.02, seed


@pytest.mark.parametrize("formation", ["square", "triangle", "hexagon", "line", "grid", "random"])
def test_paper_gain_forms_every_generic_preset_within_max_cycles(formation: str) -> None:
    for seed in range(2):
        success, collided, min_ratio, err, _ = _closed_loop(formation, "random", seed)
        assert success and not collided and min_ratio > 1.0 and err < 0.02, seed
