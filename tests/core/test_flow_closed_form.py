"""The closed-form 2 x 2 eigen-solve of the flow's linearly implicit step against ``numpy.linalg.eigh``."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.core import navigation as nav
from rantzer_envs.core.flow import _implicit_direction, _implicit_direction_2x2, eigh_2x2, flow_step
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, Obstacle, gap_trap, paper_fig1_narrow


def _matrices() -> np.ndarray:
    """Random symmetric matrices of every sign pattern and scale, plus the hard cases: multiples of ``I``,
    diagonal ones either way round, nearly singular, tiny off-diagonals, zero."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(4000, 2, 2)) * 10.0 ** rng.uniform(-6, 6, size=(4000, 1, 1))
    a = 0.5 * (a + a.transpose(0, 2, 1))
    special = np.array(
        [
            [[2.0, 0.0], [0.0, 2.0]],
            [[0.0, 0.0], [0.0, 0.0]],
            [[3.0, 0.0], [0.0, -1.0]],
            [[-1.0, 0.0], [0.0, 3.0]],
            [[1.0, 1e-300], [1e-300, 1.0]],
            [[1.0, 1.0], [1.0, 1.0]],
            [[1e8, 1.0], [1.0, 1e-8]],
            [[-5.0, 1e-12], [1e-12, -5.0]],
            [[1.0, -2.0], [-2.0, 4.0 + 1e-15]],
        ]
    )
    return np.concatenate([a, special])


def test_eigen_solve_equals_numpy_eigh() -> None:
    h = _matrices()
    w, v = eigh_2x2(h)
    w_ref, v_ref = np.linalg.eigh(h)
    scale = np.abs(h).max(axis=(1, 2))[:, None]
    assert np.all(np.abs(w - w_ref) <= 8e-16 * scale + 1e-300)
    assert np.all(w[:, 0] <= w[:, 1])
    # unit, orthogonal eigenvectors: V diag(w) V^T rebuilds the matrix
    np.testing.assert_allclose(np.einsum("bij,bik->bjk", v, v), np.broadcast_to(np.eye(2), v.shape), atol=1e-15)
    rebuilt = np.einsum("bij,bj,bkj->bik", v, w, v)
    assert np.all(np.abs(rebuilt - h).max(axis=(1, 2)) <= 8e-16 * scale[:, 0])
    # each eigenvector of a simple eigenvalue is numpy's up to its sign
    simple = (w_ref[:, 1] - w_ref[:, 0]) > 1e-6 * scale[:, 0]
    for col in (0, 1):
        dots = np.abs(np.einsum("bi,bi->b", v[simple, :, col], v_ref[simple, :, col]))
        np.testing.assert_allclose(dots, 1.0, atol=1e-9)


def test_implicit_direction_equals_the_eigh_one() -> None:
    h = _matrices()
    rng = np.random.default_rng(6)
    g = rng.normal(size=(h.shape[0], 2)) * 10.0 ** rng.uniform(-3, 3, size=(h.shape[0], 1))
    for dt in (1e-3, 0.05, 0.2, 10.0):
        fast = _implicit_direction_2x2(g, h, dt)
        ref = _implicit_direction(g, h, dt)
        # |(I + dt H_+)^-1| <= 1, and an eigenvalue is known to a few rounding errors of |H| (either solver):
        # the directions agree to that, relative to |g|
        err = np.linalg.norm(fast - ref, axis=1) / np.linalg.norm(g, axis=1)
        bound = 1e-13 + 8 * np.finfo(float).eps * dt * np.abs(h).max(axis=(1, 2))
        assert np.all(err <= bound), (dt, float(np.max(err / bound)))
        assert np.median(err) < 1e-15


@pytest.mark.parametrize("scene", [gap_trap(), paper_fig1_narrow()], ids=["gap-trap", "fig1-narrow"])
def test_flow_step_closed_form_on_a_scene(scene) -> None:
    """On a scene's Hessians (stiff near narrow gaps) the closed-form step is the eigh step to rounding."""
    rng = np.random.default_rng(9)
    lo, hi = np.asarray(scene.arena[0]), np.asarray(scene.arena[1])
    q = rng.uniform(lo, hi, size=(6000, 2))
    q = q[np.all(scene.betas(q) > 0, axis=-1)]
    args = (scene.goal, 0.3, scene.centers, scene.radii, scene.repulsion)
    grad, hess = nav.grad_phi(q, *args), nav.hess_phi(q, *args)
    fast, _ = flow_step(q, grad, hess, dt=0.2, max_speed=1.0, closed_form=True)
    plain, _ = flow_step(q, grad, hess, dt=0.2, max_speed=1.0)
    np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-13)


def test_small_eigenvalue_of_stiff_hessians_is_accurate() -> None:
    """Across a gap of width 2e-4 the Hessian's eigenvalues differ by up to ten orders of magnitude: the
    smaller one is still numpy's to a relative 1e-9 (it is taken as ``det / w``, not ``m - r``)."""
    scene = NavScene(
        goal=(0.0, -2.0),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle((-0.6, 0.0), 0.5999), Obstacle((0.6, 0.0), 0.5999)),
    )
    x = np.linspace(-1e-4, 1e-4, 41)
    y = np.concatenate([-np.geomspace(1e-6, 0.5, 40), [0.0], np.geomspace(1e-6, 0.5, 40)])
    q = np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)
    q = q[np.all(scene.betas(q) > 0, axis=-1)]
    hess = nav.hess_phi(q, scene.goal, 0.01, scene.centers, scene.radii, scene.repulsion)
    w, _v = eigh_2x2(hess)
    w_ref = np.linalg.eigvalsh(hess)
    spread = np.abs(w_ref).max(axis=1) / np.abs(w_ref).min(axis=1)
    assert spread.max() > 1e8
    np.testing.assert_allclose(w, w_ref, rtol=1e-9, atol=0)
