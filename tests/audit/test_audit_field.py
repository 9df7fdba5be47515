"""SceneField (per-point gains) against the core's phi, grad_phi and hess_phi."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.audit.field import SceneField
from rantzer_envs.core import navigation as ncore
from rantzer_envs.scenes import gap_trap, paper_fig1, random_scene


@pytest.mark.parametrize("scene", [gap_trap(), paper_fig1(), random_scene(np.random.default_rng(7))])
def test_field_matches_core(scene):
    rng = np.random.default_rng(0)
    q = rng.uniform(-3, 3, size=(400, 2))
    q = q[np.all(scene.betas(q) > 0, axis=-1)]
    k = rng.uniform(0.01, 3.0, size=q.shape[0])
    field = SceneField(scene)
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    phi = np.array([ncore.phi(p, scene.goal, kk, *args) for p, kk in zip(q, k)])
    grad = np.array([ncore.grad_phi(p, scene.goal, kk, *args) for p, kk in zip(q, k)])
    hess = np.array([ncore.hess_phi(p, scene.goal, kk, *args) for p, kk in zip(q, k)])
    np.testing.assert_allclose(field.value(q, k), phi, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(field.gradient(q, k), grad, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(field.hessian(q, k), hess, rtol=1e-12, atol=1e-12)


def test_subset_of_reaching_obstacles_is_exact():
    scene = paper_fig1()
    field, sub = SceneField(scene), SceneField(scene, (0, 1))
    # left of the middle obstacle, outside the zone of the right one (centre 1.1, zone radius 1.118)
    q = np.array([[-0.6, -0.3], [-1.0, 0.7], [-0.4, 0.6]])
    np.testing.assert_array_equal(field.repulsive_gradient(q), sub.repulsive_gradient(q))
    np.testing.assert_array_equal(field.repulsive_hessian(q), sub.repulsive_hessian(q))


def test_alignment_gain_makes_aligned_points_critical():
    scene = gap_trap()
    field = SceneField(scene)
    q = np.array([[0.0, y] for y in np.linspace(0.01, 0.8, 30)])  # the symmetry axis lies on Gamma
    k = field.alignment_gain(q)
    assert np.all(k > 0)
    g = field.gradient(q, k)
    assert np.max(np.linalg.norm(g, axis=-1) / np.linalg.norm(field.repulsive_gradient(q), axis=-1)) < 1e-12
