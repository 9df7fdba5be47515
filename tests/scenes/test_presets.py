"""Named presets match docs/theory.md; the random-scene generator is seeded and honours its knobs; forest."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rantzer_envs.core.bounds import gain_bound_formation, gain_bound_single, m1
from rantzer_envs.flows import navigation_flow
from rantzer_envs.scenes import (
    NAV_PRESETS,
    NavScene,
    forest,
    gap_trap,
    nav_scene,
    paper_fig1,
    paper_fig1_narrow,
    paper_fig2,
    paper_fig2_wide,
    random_scene,
)


def _surface_gaps(scene: NavScene) -> np.ndarray:
    c, r = scene.centers, scene.radii
    dist = np.linalg.norm(c[:, None] - c[None], axis=-1)
    gaps = dist - r[:, None] - r[None]
    return gaps[np.triu_indices(len(r), 1)]


@pytest.mark.parametrize(("make", "gap"), [(paper_fig1, 0.1), (paper_fig1_narrow, 0.02)])
def test_fig1_presets(make: object, gap: float) -> None:
    scene = make()  # type: ignore[operator]
    x = 1.0 + gap
    np.testing.assert_allclose(scene.centers, [[-x, 0.0], [0.0, 0.0], [x, 0.0]], atol=1e-15)
    np.testing.assert_allclose(scene.radii, [0.5, 0.5, 0.5])
    np.testing.assert_allclose(np.sort(_surface_gaps(scene))[:2], [gap, gap], atol=1e-12)
    assert scene.start == (0.05, -3.0) and scene.goal == (0.0, 3.0) and scene.robot_radius == 0.0
    prof = scene.repulsion
    assert (prof.k_r, prof.c, prof.d) == (0.0024665, 0.3, 1.0)
    assert m1(prof, scene.radii) == pytest.approx(0.017, abs=1e-4)
    assert gain_bound_single(prof, scene.radii) == pytest.approx(0.051, abs=3e-4)


def test_gap_trap_preset() -> None:
    scene = gap_trap()
    np.testing.assert_allclose(scene.centers, [[-0.6, 0.0], [0.6, 0.0]])
    np.testing.assert_allclose(scene.radii, [0.595, 0.595])
    assert scene.goal == (0.0, -2.0)
    prof = scene.repulsion
    assert (prof.k_r, prof.c, prof.d) == (0.01, 0.3, 1.0)
    assert gain_bound_single(prof, scene.radii) == pytest.approx(0.1407, abs=1e-4)
    assert scene.arena == ((-2.0, -3.0), (2.0, 2.0))
    beta0 = 0.6**2 - 0.595**2  # the gap's beta on the axis
    assert scene.betas((0.0, 0.0)) == pytest.approx([beta0, beta0])
    assert scene.start is not None and scene.start[1] > 0  # starts behind the gap


@pytest.mark.parametrize(("make", "sensing"), [(paper_fig2, 0.0035), (paper_fig2_wide, 0.0175)])
def test_fig2_presets_are_the_corrected_square(make: object, sensing: float) -> None:
    spec = make()  # type: ignore[operator]
    assert spec.num_robots == 4 and spec.sensing_range == pytest.approx(sensing)
    s = 0.02
    c = {(i, j): np.array(v) for (i, j), v in zip(spec.edges, spec.offsets)}
    c.update({(j, i): -v for (i, j), v in list(c.items())})
    # paper numbering 1..4 -> 0..3: c_12 = c_43 = -[0.02, 0], c_14 = c_23 = [0, 0.02] (docs/theory.md, "Smaller errata")
    np.testing.assert_allclose(c[(0, 1)], [-s, 0.0])
    np.testing.assert_allclose(c[(3, 2)], [-s, 0.0])
    np.testing.assert_allclose(c[(0, 3)], [0.0, s])
    np.testing.assert_allclose(c[(1, 2)], [0.0, s])
    dist = np.linalg.norm(spec.desired[:, None] - spec.desired[None], axis=-1)
    np.testing.assert_allclose(np.sort(dist[np.triu_indices(4, 1)]), [s] * 4 + [s * np.sqrt(2)] * 2)
    zone = float(spec.repulsion.zone_radius(2 * spec.robot_radius))
    assert spec.sensing_range >= zone * (1 - 1e-12)
    assert spec.desired.min() > -s and spec.start is not None
    # the documented recipe: bound (11) about 1 for both sensing radii
    assert gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees) == pytest.approx(1.0, rel=0.2)


def test_preset_registry_resolves_names() -> None:
    assert set(NAV_PRESETS) >= {"paper-fig1", "paper-fig1-narrow", "gap-trap"}
    for name, make in NAV_PRESETS.items():
        assert nav_scene(name) == make()
        assert make().name == name
    scene = paper_fig1()
    assert nav_scene(scene) is scene


def test_random_scene_is_seeded() -> None:
    a = random_scene(np.random.default_rng(123))
    b = random_scene(np.random.default_rng(123))
    c = random_scene(np.random.default_rng(124))
    assert a == b
    assert a != c


@pytest.mark.parametrize("disjoint_zones", [False, True])
@pytest.mark.parametrize("robot_radius", [0.0, 0.1])
def test_random_scene_geometry(disjoint_zones: bool, robot_radius: float) -> None:
    for seed in range(10):
        scene = random_scene(
            np.random.default_rng(seed),
            num_obstacles=6,
            disjoint_zones=disjoint_zones,
            robot_radius=robot_radius,
        )
        assert len(scene.obstacles) == 6 and scene.robot_radius == robot_radius
        assert np.all(_surface_gaps(scene) > 0)
        d = scene.repulsion.d
        assert np.all(scene.betas(scene.goal) >= d) and np.all(scene.betas(scene.start) >= d)
        assert scene.arena is not None
        lo, hi = np.array(scene.arena[0]), np.array(scene.arena[1])
        assert np.all(scene.centers - scene.radii[:, None] >= lo) and np.all(scene.centers + scene.radii[:, None] <= hi)
        assert np.hypot(scene.goal[0] - scene.start[0], scene.goal[1] - scene.start[1]) >= 4.0  # type: ignore[index]
        if disjoint_zones:
            zr = scene.zone_radii()
            dist = np.linalg.norm(scene.centers[:, None] - scene.centers[None], axis=-1)
            iu = np.triu_indices(6, 1)
            assert np.all(dist[iu] > (zr[:, None] + zr[None])[iu])


def test_narrow_gap_prob_changes_gap_statistics() -> None:
    def min_gaps(prob: float) -> np.ndarray:
        return np.array(
            [_surface_gaps(random_scene(np.random.default_rng(s), narrow_gap_prob=prob)).min() for s in range(25)]
        )

    never, always = min_gaps(0.0), min_gaps(1.0)
    assert np.all(always <= 0.15 + 1e-12)  # narrow_gap_range = (0.02, 0.15)
    assert np.median(never) > 2 * np.median(always)
    assert np.mean(never <= 0.15) < 0.5
    # and the number of narrow pairs grows with the knob
    narrow_pairs = [
        np.mean(
            [
                np.sum(_surface_gaps(random_scene(np.random.default_rng(s), narrow_gap_prob=p)) <= 0.15)
                for s in range(15)
            ]
        )
        for p in (0.0, 0.5, 1.0)
    ]
    assert narrow_pairs[0] < narrow_pairs[1] < narrow_pairs[2]


def test_disjoint_zones_scene_has_no_trap() -> None:
    """docs/theory.md, "What is true": with disjoint zones every start reaches the goal, even at a small gain."""
    scene = random_scene(np.random.default_rng(4), num_obstacles=5, disjoint_zones=True)
    assert scene.arena is not None
    rng = np.random.default_rng(0)
    starts = rng.uniform(scene.arena[0], scene.arena[1], size=(120, 2))
    starts = starts[np.all(scene.betas(starts) > 0.05, axis=-1)][:40]
    result = navigation_flow(scene, 0.05, starts, max_steps=4000)
    assert np.all(result.converged)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"num_obstacles": -1}, "num_obstacles"),
        ({"narrow_gap_prob": 1.5}, "narrow_gap_prob"),
        ({"num_obstacles": 400}, "num_obstacles=400: discs .* cannot fit"),  # rejected at once by area
        ({"num_obstacles": 90, "max_attempts": 2}, "num_obstacles=90: could not place"),
        ({"max_attempts": 0}, "max_attempts"),
        ({"radius_range": (0.0, 0.5)}, "radius_range"),
        ({"arena": ((0.0, 0.0), (0.5, 0.5))}, "arena"),
    ],
)
def test_random_scene_validation(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        random_scene(np.random.default_rng(0), **kwargs)  # type: ignore[arg-type]


def test_forest_is_a_large_seeded_map_with_narrow_gaps_and_far_endpoints() -> None:
    scene = forest()
    assert nav_scene("forest") is scene  # built once, shared (scenes are immutable)
    m = len(scene.obstacles)
    assert 2000 <= m <= 5000
    assert scene.arena == ((-40.0, -40.0), (40.0, 40.0)) and scene.robot_radius == 0.0
    assert scene.start is not None and np.hypot(*np.subtract(scene.goal, scene.start)) > 70.0
    d = scene.repulsion.d
    assert np.all(scene.betas(scene.start) >= d) and np.all(scene.betas(scene.goal) >= d)
    (x0, y0), (x1, y1) = scene.arena
    c, r = scene.centers, scene.radii
    assert np.all(c - r[:, None] >= [x0, y0]) and np.all(c + r[:, None] <= [x1, y1])
    pairs = cKDTree(c).query_pairs(1.2, output_type="ndarray")
    gaps = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1) - r[pairs[:, 0]] - r[pairs[:, 1]]
    assert gaps.min() > 0.01
    assert np.sum(gaps <= 0.15) >= 0.2 * m  # many narrow gaps


def test_forest_needs_at_most_the_default_k_table_rows() -> None:
    """Each zone overlaps at most 7 others, and no sampled point lies in more than 8 zones."""
    scene = forest()
    c, zones = scene.centers, scene.zone_radii()
    tree = cKDTree(c)
    pairs = tree.query_pairs(2.0 * float(zones.max()), output_type="ndarray")
    dist = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
    touching = pairs[dist < zones[pairs[:, 0]] + zones[pairs[:, 1]]]
    assert np.bincount(touching.ravel(), minlength=len(zones)).max() <= 7
    q = np.random.default_rng(0).uniform(-40.0, 40.0, (20_000, 2))
    depth = [
        int(np.sum(scene.betas(p)[near] < scene.repulsion.d))
        for p, near in zip(q, tree.query_ball_point(q, float(zones.max())))
    ]
    assert 3 <= max(depth) <= 8


def test_forest_is_deterministic() -> None:
    first = forest()
    forest.cache_clear()
    try:
        again = forest()
    finally:
        forest.cache_clear()
    np.testing.assert_array_equal(again.centers, first.centers)
    np.testing.assert_array_equal(again.radii, first.radii)
