"""The zone index and the local field: exactly the full field, because repulsion vanishes outside its zone."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.audit.critical import MERGE_DISTANCE, _merge
from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.geometry import cluster_labels, overlapping_pairs, zone_index
from rantzer_envs.audit.lens import GROWTH, graded_axis
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, Obstacle, gap_trap, paper_fig1, random_scene


def grid_map(nx: int, ny: int, spacing: float = 1.7, radius: float = 0.5) -> NavScene:
    obstacles = tuple(Obstacle((i * spacing, j * spacing), radius) for i in range(nx) for j in range(ny))
    return NavScene(
        goal=((nx // 2 - 0.5) * spacing, (ny // 2 - 0.5) * spacing),
        repulsion=RepulsiveProfile(k_r=0.001, c=0.3, d=1.0),
        obstacles=obstacles,
        arena=((-spacing, -spacing), (nx * spacing, ny * spacing)),
    )


def mixed_radii() -> NavScene:
    rng = np.random.default_rng(5)
    obstacles = tuple(Obstacle(tuple(rng.uniform(-8, 8, 2)), float(rng.uniform(0.05, 0.9))) for _ in range(60))
    keep: list[Obstacle] = []
    for o in obstacles:  # discs must not overlap each other
        if all(np.hypot(*np.subtract(o.center, p.center)) > o.radius + p.radius + 0.01 for p in keep):
            keep.append(o)
    return NavScene(goal=(9.5, 9.5), repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0), obstacles=tuple(keep))


SCENES = [gap_trap(), paper_fig1(), random_scene(np.random.default_rng(7)), grid_map(6, 5), mixed_radii()]


@pytest.mark.parametrize("beta_over_d", [1.0, 1.0 + 1e-15, 1.5, 10.0, 1e6])
def test_repulsion_is_exactly_zero_outside_the_zone(beta_over_d):
    """r, r' and r'' are exactly 0 for beta >= d: an obstacle adds nothing outside its zone."""
    for prof in (RepulsiveProfile(0.01, 0.3, 1.0), RepulsiveProfile(0.001, 0.2, 1.2), RepulsiveProfile(5.0, 1.0, 6.0)):
        beta = np.array([beta_over_d * prof.d])
        assert prof.value(beta)[0] == 0.0 and prof.d1(beta)[0] == 0.0 and prof.d2(beta)[0] == 0.0
        inside = np.array([prof.d * (1 - 1e-3)])
        assert prof.d1(inside)[0] < 0  # ... and not zero just inside it


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_index_lists_every_zone_that_contains_a_point(scene):
    index = zone_index(scene)
    lo, hi = index.origin - 1.0, index.origin + index.cell * np.array(index.shape) + 1.0
    q = np.random.default_rng(0).uniform(lo, hi, size=(20000, 2))
    rows, valid = index.neighbours(q)
    listed = np.zeros((q.shape[0], len(scene.obstacles)), dtype=bool)
    listed[np.nonzero(valid)[0], rows[valid]] = True
    in_zone = scene.betas(q) < scene.repulsion.d
    assert not np.any(in_zone & ~listed)
    full = np.min(np.linalg.norm(q[:, None] - scene.centers, axis=-1) - scene.inflated_radii, axis=-1)
    np.testing.assert_array_equal(index.surface_distance(q), full)


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_local_field_equals_the_full_field(scene):
    rng = np.random.default_rng(1)
    lo, hi = scene.centers.min(axis=0) - 2, scene.centers.max(axis=0) + 2
    q = rng.uniform(lo, hi, size=(5000, 2))
    # points right next to the surfaces and inside obstacles, where the terms are largest or undefined
    o = rng.integers(len(scene.obstacles), size=2000)
    ang = rng.uniform(0, 2 * np.pi, size=2000)
    rad = scene.inflated_radii[o] * rng.uniform(0.9, 1.02, size=2000)
    q = np.concatenate([q, scene.centers[o] + rad[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)])
    k = rng.uniform(0.001, 2.0, size=q.shape[0])
    full, local = SceneField(scene), SceneField(scene, index=zone_index(scene))
    free = full.free(q)
    assert (~free).sum() > 100
    np.testing.assert_array_equal(local.free(q), free)
    f = free
    for name in ("value", "gradient", "hessian"):
        a, b = getattr(full, name)(q[f], k[f]), getattr(local, name)(q[f], k[f])
        np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-15 * np.max(np.abs(a)), err_msg=name)
    assert np.all(np.isinf(local.value(q[~f], k[~f])))
    assert np.all(np.isnan(local.gradient(q[~f], k[~f])))
    # the core's robot-centred kernel against the core's whole-scene functions
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    np.testing.assert_allclose(
        local.repulsive_hessian(q[f]), ncore.repulsive_hessian(q[f], *args), rtol=1e-13, atol=1e-15
    )


def test_pairs_and_clusters_match_brute_force():
    scene = mixed_radii()
    z, c = scene.zone_radii(), scene.centers
    brute = [(i, j) for i in range(len(z)) for j in range(i + 1, len(z)) if np.linalg.norm(c[i] - c[j]) < z[i] + z[j]]
    assert overlapping_pairs(scene) == brute and len(brute) > 10
    labels = cluster_labels(scene)
    for i, j in brute:
        assert labels[i] == labels[j]
    # obstacles in different clusters have disjoint zones
    diff = labels[:, None] != labels[None]
    dist = np.linalg.norm(c[:, None] - c[None], axis=-1)
    assert np.all(dist[diff] >= (z[:, None] + z[None])[diff])
    assert labels[0] == 0 and np.all(np.diff(np.unique(labels)) == 1)


def test_merge_is_the_greedy_merge():
    rng = np.random.default_rng(3)
    centres = rng.uniform(-1, 1, size=(40, 2))
    pts = np.concatenate([centres[rng.integers(40, size=3000)] + rng.normal(scale=3e-8, size=(3000, 2))])
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]
    expected: list[int] = []
    for n in range(pts.shape[0]):
        if not any(np.linalg.norm(pts[n] - pts[m]) < MERGE_DISTANCE for m in expected):
            expected.append(n)
    assert _merge(pts) == expected


def _graded_axis_loop(lo: float, hi: float, center: float, h0: float, hmax: float) -> np.ndarray:
    """The node-by-node loop the vectorised graded axis replaces."""
    center = min(max(center, lo), hi)
    out = [center]
    for sign, end in ((1.0, hi), (-1.0, lo)):
        x, h = center, h0
        while sign * (end - x) > 0:
            x = x + sign * h
            out.append(min(x, end) if sign > 0 else max(x, end))
            h = min(h * GROWTH, hmax)
    return np.unique(np.array(out))


def test_graded_axis_equals_the_loop():
    rng = np.random.default_rng(2)
    for _ in range(500):
        lo, hi = sorted(rng.uniform(-2, 2, 2))
        hmax = rng.uniform(0.005, 0.05)
        args = (lo, hi, rng.uniform(lo - 0.5, hi + 0.5), hmax * 10 ** rng.uniform(-6, 0), hmax)
        np.testing.assert_array_equal(graded_axis(*args), _graded_axis_loop(*args))


@pytest.mark.parametrize("scene", SCENES[2:], ids=lambda s: s.name)
def test_segment_tables_give_the_per_point_numbers(scene):
    """Bisection keeps one table per grid edge: the same gradient, bit for bit, as a lookup per point."""
    field = SceneField(scene, index=zone_index(scene))
    rng = np.random.default_rng(4)
    lo, hi = scene.centers.min(axis=0) - 1, scene.centers.max(axis=0) + 1
    a = rng.uniform(lo, hi, size=(4000, 2))
    b = a + rng.normal(scale=0.02, size=a.shape)
    centers, radii, valid, ok = field.index.segment_tables(a, b)
    assert ok.mean() > 0.99
    t = rng.uniform(0, 1, size=(a.shape[0], 1))
    mid = (a + t * (b - a))[ok]
    free, _v, grad, _h = ncore.gathered_repulsion(mid, centers[ok], radii[ok], valid[ok], scene.repulsion, 1)
    np.testing.assert_array_equal(free, field.free(mid))
    np.testing.assert_array_equal(grad[free], field.repulsive_gradient(mid[free]))
