"""Critical points at a gain: the documented figures and the defining residuals."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.audit.critical import MERGE_DISTANCE, find_critical_points
from rantzer_envs.audit.spectrum import trap_spectrum
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.scenes import gap_trap, paper_fig1, paper_fig1_narrow, random_scene
from tests.audit.reference_scenes import scenes

REFERENCE_SCENES = scenes()


def spurious(points) -> int:
    return sum(p.spurious_minimum for p in points)


def bound(scene) -> float:
    return gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)


def euler_count(points) -> int:
    """``#minima - #saddles + #maxima``."""
    sign = {"minimum": 1, "saddle": -1, "maximum": 1}
    return sum(sign[p.kind] for p in points)


def check_residuals(scene, k_a, points) -> None:
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    assert sum(p.is_goal for p in points) == 1
    for p in points:
        q = np.asarray(p.q)
        assert np.all(scene.betas(q) > 0)
        assert np.linalg.norm(ncore.grad_phi(q, scene.goal, k_a, *args)) < 1e-8
        eig = np.linalg.eigvalsh(ncore.hess_phi(q, scene.goal, k_a, *args))
        np.testing.assert_allclose(p.eigenvalues, eig, rtol=1e-9)
        expected = "minimum" if eig[0] > 0 else ("maximum" if eig[1] < 0 else "saddle")
        assert p.kind == expected
    pts = np.array([p.q for p in points])
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts))
    assert dist.min() > MERGE_DISTANCE


@pytest.mark.parametrize("factor", [2.0, 10.0])
def test_gap_trap_is_trapped_above_the_paper_bound(factor):
    scene = gap_trap()
    k_a = factor * bound(scene)
    points = find_critical_points(scene, k_a)
    check_residuals(scene, k_a, points)
    assert spurious(points) >= 1
    trap = next(p for p in points if p.spurious_minimum)
    assert abs(trap.q[0]) < 1e-9 and trap.q[1] > 0  # on the axis, behind the gap


def test_paper_fig1_theory_7():
    scene = paper_fig1()
    low = find_critical_points(scene, 0.02)
    check_residuals(scene, 0.02, low)
    assert spurious(low) >= 1
    high = find_critical_points(scene, 0.2)
    check_residuals(scene, 0.2, high)
    assert spurious(high) == 0
    narrow = paper_fig1_narrow()
    k_a = 10 * bound(narrow)
    points = find_critical_points(narrow, k_a)
    check_residuals(narrow, k_a, points)
    assert spurious(points) >= 1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_safe_gain_separates_trapped_from_safe(seed):
    """Just below sup T a spurious minimum exists (the fold); just above, none (non-disjoint scenes)."""
    scene = random_scene(np.random.default_rng(seed))
    sup = trap_spectrum(scene).sup
    assert sup > 0
    assert spurious(find_critical_points(scene, 0.999 * sup)) >= 1
    above = find_critical_points(scene, 1.01 * sup)
    check_residuals(scene, 1.01 * sup, above)
    assert spurious(above) == 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3, 13))
def test_no_spurious_minimum_anywhere_above_the_safe_gain(seed):
    """The critical-point search (complete by the Morse count) confirms sup T from above (on the reference's
    random scenes, each with a trap)."""
    scene = REFERENCE_SCENES[f"random{seed}"]
    sup = trap_spectrum(scene).sup
    assert spurious(find_critical_points(scene, 0.999 * sup)) >= 1
    for factor in (1.01, 1.5, 4.0):
        points = find_critical_points(scene, factor * sup)
        assert spurious(points) == 0, factor
        assert euler_count(points) == 1 - len(scene.obstacles), factor


def test_disjoint_scene_has_one_saddle_per_obstacle_at_the_paper_gain():
    scene = random_scene(np.random.default_rng(11), disjoint_zones=True)
    k_a = 1.1 * bound(scene)
    points = find_critical_points(scene, k_a)
    check_residuals(scene, k_a, points)
    assert spurious(points) == 0
    saddles = [p for p in points if p.kind == "saddle"]
    assert len(saddles) >= len(scene.obstacles)
    goal = np.asarray(scene.goal)
    for s in saddles:  # docs/theory.md, "What is true": on the ray from q* through the active obstacle's centre
        o = int(np.argmin(scene.betas(s.q)))
        u, w = np.asarray(s.q) - goal, scene.centers[o] - goal
        assert abs(u[0] * w[1] - u[1] * w[0]) < 1e-6 * np.linalg.norm(u) * np.linalg.norm(w)


@pytest.mark.slow
def test_fifty_disjoint_scenes_have_no_spurious_minimum():
    for seed in range(50):
        scene = random_scene(np.random.default_rng(1000 + seed), disjoint_zones=True)
        from rantzer_envs.audit import safe_gain, zones_disjoint

        assert zones_disjoint(scene)
        assert safe_gain(scene) == 0.0
        for factor in (0.01, 1.0, 10.0):
            points = find_critical_points(scene, factor * bound(scene))
            assert spurious(points) == 0, (seed, factor)
            assert euler_count(points) == 1 - len(scene.obstacles), (seed, factor)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(0, 20))
def test_no_critical_point_is_missed_morse_count(seed):
    """phi is a proper Morse function on the plane minus M discs (+inf on their boundaries and at
    infinity), so #minima - #saddles + #maxima = Euler characteristic = 1 - M at non-degenerate gains.
    A missed critical point (e.g. the stiff saddle in a narrow gap) breaks the count."""
    scene = random_scene(np.random.default_rng(seed))
    for k_a in (0.05, 0.3, 1.0):
        points = find_critical_points(scene, k_a)
        assert euler_count(points) == 1 - len(scene.obstacles), k_a


def test_morse_count_on_presets():
    for scene, gains in ((gap_trap(), (0.14, 1.4, 14.0)), (paper_fig1(), (0.02, 0.2)), (paper_fig1_narrow(), (0.51,))):
        for k_a in gains:
            assert euler_count(find_critical_points(scene, k_a)) == 1 - len(scene.obstacles), (scene.name, k_a)
