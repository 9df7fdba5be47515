"""The episode sampler: its compiled twin draws the same scenes, a row depends on its own generator only, and
the scenes have the distribution the config documents (counts, sizes, gaps, narrow pairs, clearances)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.scenes import forest, sampling
from rantzer_envs.scenes.sampling import MIN_GAP, WALL_MARGIN, draw_free_points, draw_scenes, scene_free_space
from rantzer_envs.scenes.sampling_kernels import first_ends_compiled, first_free_compiled, place_discs_compiled

SPECS = [
    (RandomScenes(), 8),
    (RandomScenes(num_obstacles=12, half_size=3.0, radius_range=(0.2, 0.9), narrow_gap_prob=0.6), None),
    (RandomScenes(robot_radius=0.2, min_start_goal=6.0, narrow_gap_prob=0.8), 3),
    (RandomScenes(num_obstacles=60, half_size=8.0), 4),
    (RandomScenes(num_obstacles=40, half_size=14.0, disjoint_zones=True), 8),
    (RandomScenes(num_obstacles=300, half_size=20.0), 8),
    (RandomScenes(num_obstacles=0), 8),
]


@pytest.mark.parametrize(("spec", "max_active"), SPECS, ids=range(len(SPECS)))
def test_the_compiled_goal_and_start_search_finds_the_numpy_points(spec: RandomScenes, max_active: int | None) -> None:
    """``search=first_ends_compiled`` (the first round of the goal and start search compiled) draws the same
    episodes, bit for bit, alone or among other rows, and so does a search whose first round finds nothing."""
    seeds = list(range(30))
    a = draw_scenes([np.random.default_rng(s) for s in seeds], spec, max_active, place_discs_compiled)
    b = draw_scenes([np.random.default_rng(s) for s in seeds], spec, max_active, search=first_ends_compiled)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    one = draw_scenes([np.random.default_rng(seeds[5])], spec, max_active, search=first_ends_compiled)
    for x, y in zip(a, one):
        np.testing.assert_array_equal(x[5], y[0])
    # every first point on a disc centre (inside its zone), half of them: later rounds read the generators
    n = 6
    cx, cy = np.tile(a.cx[:n, :1], (1, 1)), np.tile(a.cy[:n, :1], (1, 1))
    r2 = (a.radius[:n, :1] + spec.robot_radius) ** 2
    box = sampling.shrunk_box(spec.arena, WALL_MARGIN + spec.robot_radius)
    first = np.random.default_rng(1).random((n, 2 * sampling.POINTS))
    if spec.num_obstacles:
        first[::2, 0::2] = (cx[::2] - box[0]) / box[2]
        first[::2, 1::2] = (cy[::2] - box[1]) / box[3]
        cx, cy = cx.copy(), cy.copy()
    else:
        cx, cy, r2 = np.zeros((n, 0)), np.zeros((n, 0)), np.zeros((n, 0))
    runs = []
    for search in (None, first_ends_compiled):
        rngs = [np.random.default_rng(40 + i) for i in range(n)]
        runs.append(sampling._goal_and_start(rngs, first, cx, cy, r2, spec, box, search))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][1].all()


def zone_degrees(centers: np.ndarray, zones: np.ndarray) -> np.ndarray:
    """How many other repulsion zones (discs of radius ``zones``) each zone overlaps."""
    if len(zones) < 2:
        return np.zeros(len(zones), dtype=np.int64)
    pairs = cKDTree(centers).query_pairs(2.0 * float(zones.max()), output_type="ndarray")
    dist = np.linalg.norm(centers[pairs[:, 0]] - centers[pairs[:, 1]], axis=1)
    touching = pairs[dist < zones[pairs[:, 0]] + zones[pairs[:, 1]]]
    return np.bincount(touching.ravel(), minlength=len(zones))


@pytest.mark.parametrize(("spec", "max_active"), SPECS, ids=range(len(SPECS)))
def test_the_compiled_twin_draws_the_numpy_scenes_and_a_row_depends_on_its_generator_only(
    spec: RandomScenes, max_active: int | None
) -> None:
    seeds = list(range(12))
    a = draw_scenes([np.random.default_rng(s) for s in seeds], spec, max_active)
    b = draw_scenes([np.random.default_rng(s) for s in seeds], spec, max_active, place_discs_compiled)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    for i in (0, 7):  # alone, or among other rows: the same scene
        one = draw_scenes([np.random.default_rng(seeds[i])], spec, max_active, place_discs_compiled)
        for x, y in zip(a, one):
            np.testing.assert_array_equal(x[i], y[0])
    assert a.cx.shape == (12, spec.num_obstacles)


@pytest.mark.parametrize(("spec", "max_active"), SPECS, ids=range(len(SPECS)))
def test_scenes_are_valid_and_keep_every_documented_clearance(spec: RandomScenes, max_active: int | None) -> None:
    drawn = draw_scenes([np.random.default_rng(100 + s) for s in range(20)], spec, max_active, place_discs_compiled)
    (x0, y0), (x1, y1) = spec.arena
    r0, r1 = spec.radius_range
    margin = WALL_MARGIN + spec.robot_radius
    for i in range(20):
        scene = drawn.scene(i, spec)  # validates: disjoint discs inside the arena, goal and start clear
        c, r = scene.centers.reshape(-1, 2), scene.radii
        assert np.all((r >= r0) & (r <= r1))
        assert np.all((c[:, 0] - r >= x0) & (c[:, 0] + r <= x1) & (c[:, 1] - r >= y0) & (c[:, 1] + r <= y1))
        if len(r) > 1:
            gap = np.linalg.norm(c[:, None] - c[None], axis=2) - r[:, None] - r[None]
            np.fill_diagonal(gap, np.inf)
            # surface gaps: above MIN_GAP, or a narrow pair's (at least the narrow range's low end)
            assert gap.min() >= min(MIN_GAP, spec.narrow_gap_range[0]) - 1e-12
            if spec.disjoint_zones:
                z = scene.zone_radii()
                dist = np.linalg.norm(c[:, None] - c[None], axis=2) + np.diag(np.full(len(r), np.inf))
                assert np.all(dist > z[:, None] + z[None])
        for p in (scene.goal, scene.start):
            assert p is not None
            assert np.all(scene.betas(p) >= spec.repulsion.d)
            assert x0 + margin <= p[0] <= x1 - margin and y0 + margin <= p[1] <= y1 - margin
        assert scene.start is not None
        assert math.dist(scene.goal, scene.start) >= spec.min_start_goal
        if max_active is not None and spec.num_obstacles > max_active:
            assert zone_degrees(c, scene.zone_radii()).max(initial=0) <= max_active - 1


def _one_by_one(rng: np.random.Generator, spec: RandomScenes) -> tuple[np.ndarray, np.ndarray]:
    """An independent reference of the documented process: one disc at a time, each from fresh tries."""
    (x0, y0), (x1, y1) = spec.arena
    while True:
        c: list[tuple[float, float]] = []
        r: list[float] = []
        for _ in range(spec.num_obstacles):
            for _try in range(200):
                ri = rng.uniform(*spec.radius_range)
                if c and rng.random() < spec.narrow_gap_prob:
                    k = int(rng.integers(len(c)))
                    t = rng.uniform(0, 2 * math.pi)
                    dist = r[k] + ri + rng.uniform(*spec.narrow_gap_range)
                    p = (c[k][0] + dist * math.cos(t), c[k][1] + dist * math.sin(t))
                else:
                    p = (rng.uniform(x0 + ri, x1 - ri), rng.uniform(y0 + ri, y1 - ri))
                if not (x0 <= p[0] - ri and p[0] + ri <= x1 and y0 <= p[1] - ri and p[1] + ri <= y1):
                    continue
                if all(math.dist(p, q) > ri + rq + MIN_GAP for q, rq in zip(c, r)):
                    c.append(p)
                    r.append(ri)
                    break
            else:
                break
        if len(c) == spec.num_obstacles:
            return np.array(c), np.array(r)


def _narrow_fraction(centers: np.ndarray, radii: np.ndarray, spec: RandomScenes) -> float:
    """The fraction of discs with a neighbour at a surface gap inside the narrow-gap range."""
    gap = np.linalg.norm(centers[:, None] - centers[None], axis=2) - radii[:, None] - radii[None]
    np.fill_diagonal(gap, np.inf)
    g0, g1 = spec.narrow_gap_range
    return float(np.mean(((gap >= g0) & (gap <= g1)).any(axis=1)))


@pytest.mark.parametrize("prob", [0.25, 0.8])
def test_narrow_pairs_are_as_frequent_as_in_the_one_by_one_process(prob: float) -> None:
    spec = RandomScenes(narrow_gap_prob=prob)
    n = 400
    drawn = draw_scenes([np.random.default_rng(s) for s in range(n)], spec, 8, place_discs_compiled)
    ours = [_narrow_fraction(np.stack((drawn.cx[i], drawn.cy[i]), 1), drawn.radius[i], spec) for i in range(n)]
    rng = np.random.default_rng(12345)
    ref = [_narrow_fraction(*_one_by_one(rng, spec), spec) for _ in range(n)]
    # two samples of one law: the means agree within a few standard errors
    se = math.sqrt((np.var(ours) + np.var(ref)) / n)
    assert abs(np.mean(ours) - np.mean(ref)) < 4.0 * se
    assert np.mean(ours) > 0.5 * prob  # narrow pairs are common, not an edge case
    r_ours = drawn.radius.ravel()
    assert abs(r_ours.mean() - np.mean(spec.radius_range)) < 0.02  # radii uniform in the range


def test_the_zone_limit_binds_only_when_asked_for_in_2000_obstacle_scenes() -> None:
    spec = RandomScenes(num_obstacles=2000, half_size=50.0)
    limited = draw_scenes([np.random.default_rng(3)], spec, 8, place_discs_compiled)
    scene = limited.scene(0, spec)
    assert len(scene.obstacles) == 2000
    assert zone_degrees(scene.centers, scene.zone_radii()).max() <= 7  # no point lies in more than 8 zones
    free = draw_scenes([np.random.default_rng(s) for s in range(3)], spec, None, place_discs_compiled)
    most = max(
        zone_degrees(np.stack((free.cx[i], free.cy[i]), 1), np.sqrt(spec.repulsion.d + free.radius[i] ** 2)).max()
        for i in range(3)
    )
    assert most >= 8
    # the numpy reference draws that very scene too
    same = draw_scenes([np.random.default_rng(3)], spec, 8)
    for x, y in zip(limited, same):
        np.testing.assert_array_equal(x, y)


def test_free_points_of_a_large_scene_read_the_grid_as_the_full_scan(monkeypatch: pytest.MonkeyPatch) -> None:
    scene = forest()
    assert scene.arena is not None
    space = scene_free_space(scene, scene.arena)
    starts = draw_free_points([np.random.default_rng(s) for s in range(10)], space, "forest")
    for p in starts:
        assert np.all(scene.betas(p) >= scene.repulsion.d)
    monkeypatch.setattr(sampling, "GRID_MIN", 10**9)
    full = scene_free_space(scene, scene.arena)
    np.testing.assert_array_equal(draw_free_points([np.random.default_rng(s) for s in range(10)], full, "x"), starts)
    assert full._table is None and space._table is not None


def test_an_impossible_request_names_the_field() -> None:
    spec = RandomScenes(num_obstacles=400, half_size=5.0)
    with pytest.raises(ValueError, match=r"num_obstacles=400: could not place"):
        draw_scenes([np.random.default_rng(0)], spec, None, place_discs_compiled, attempts=2)


def test_free_points_are_each_generators_first_free_point_whatever_rows_draw_with_it() -> None:
    """Rows drawn together get what each draws alone: the first point of its own stream of uniform points of
    the box (two uniforms each, :data:`POINTS` per round) outside every zone, checked one by one here."""
    scene = forest()
    assert scene.arena is not None
    space = scene_free_space(scene, scene.arena)
    seeds = list(range(25))
    together = draw_free_points([np.random.default_rng(s) for s in seeds], space, "forest")
    for i, seed in enumerate(seeds):
        alone = draw_free_points([np.random.default_rng(seed)], space, "forest")
        np.testing.assert_array_equal(alone[0], together[i])
        rng = np.random.default_rng(seed)
        first = None
        while first is None:
            u = rng.random(2 * sampling.POINTS)
            for x, y in zip(space.x0 + space.wx * u[0::2], space.y0 + space.wy * u[1::2]):
                if np.all(scene.betas(np.array([x, y])) >= scene.repulsion.d):
                    first = (x, y)
                    break
        assert tuple(together[i]) == first


@pytest.mark.parametrize("scene_name", ["forest", "paper-fig1"])
def test_the_compiled_free_point_test_draws_the_numpy_points(scene_name: str) -> None:
    """``search=first_free_compiled`` (gridded for the forest, every disc for a small scene): the same points."""
    from rantzer_envs.scenes.presets import nav_scene

    scene = nav_scene(scene_name)
    assert scene.arena is not None
    space = scene_free_space(scene, scene.arena)
    assert (space._table is None) == (scene_name != "forest")
    seeds = list(range(40))
    a = draw_free_points([np.random.default_rng(s) for s in seeds], space, "x")
    b = draw_free_points([np.random.default_rng(s) for s in seeds], space, "x", first_free_compiled)
    np.testing.assert_array_equal(a, b)
