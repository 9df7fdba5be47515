"""The lidar kernel agrees with pymunk ray casts (walls and discs) to 1e-9, batched and at B = 1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rantzer_envs.scenes.spatial import ObstacleIndex
from rantzer_envs.world import lidar as lidar_module
from rantzer_envs.world.lidar import lidar, ray_angles
from rantzer_envs.world.pymunk_world import World


def _scene(rng: np.random.Generator, m: int, half: float) -> tuple[np.ndarray, np.ndarray]:
    """Disjoint discs by rejection (radius 0.1-0.6) in ``[-half, half]^2``."""
    centers: list[np.ndarray] = []
    radii: list[float] = []
    while len(radii) < m:
        r = float(rng.uniform(0.1, 0.6))
        p = rng.uniform(-half + r, half - r, 2)
        if all(np.hypot(*(p - c)) > r + rc + 0.02 for c, rc in zip(centers, radii)):
            centers.append(p)
            radii.append(r)
    return np.array(centers).reshape(-1, 2), np.array(radii)


def _free_points(rng: np.random.Generator, c: np.ndarray, r: np.ndarray, half: float, n: int) -> np.ndarray:
    out = []
    while len(out) < n:
        p = rng.uniform(-half + 0.01, half - 0.01, 2)
        if r.size == 0 or np.all(np.hypot(*(p - c).T) > r + 1e-3):
            out.append(p)
    return np.array(out)


def _rows(q: np.ndarray, c: np.ndarray, r: np.ndarray, half: float, has_arena: bool) -> tuple[np.ndarray, ...]:
    n = q.shape[0]
    lo = np.full((n, 2), -half)
    hi = np.full((n, 2), half)
    cand = (np.tile(c[:, 0], (n, 1)), np.tile(c[:, 1], (n, 1)), np.tile(r, (n, 1)), np.ones((n, r.size), bool))
    return (*cand, lo, hi, np.full(n, has_arena))


@pytest.mark.parametrize(
    ("m", "num_rays", "max_range", "arena"),
    [(0, 8, 3.0, True), (12, 32, 2.5, True), (40, 64, 20.0, True), (25, 16, 4.0, False)],
)
def test_ranges_equal_pymunk_ray_casts(m: int, num_rays: int, max_range: float, arena: bool) -> None:
    rng = np.random.default_rng(m + num_rays)
    half = 5.0
    c, r = _scene(rng, m, half)
    world = World(c, r, 0.0, 1, ((-half, -half), (half, half)) if arena else None)
    angles = ray_angles(num_rays)
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    q = _free_points(rng, c, r, half, 60)
    got = lidar(q, *_rows(q, c, r, half, arena), angles, max_range)
    want = np.array([world.ray_cast(p, dirs, max_range) for p in q])
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-9)
    assert np.any(got < max_range) and (m == 0 or np.any(got > 0.0))
    for b in range(0, q.shape[0], 13):  # B = 1 gives the same ranges
        one = lidar(q[b : b + 1], *(a[b : b + 1] for a in _rows(q, c, r, half, arena)), angles, max_range)
        np.testing.assert_array_equal(one[0], got[b])


def test_grazing_and_axis_aligned_rays() -> None:
    c = np.array([[2.0, 1.0], [-2.0, 0.0]])
    r = np.array([1.0, 0.5])
    q = np.array([[0.0, 0.0]])
    angles = np.array([0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi, math.atan2(1.0, 2.0)])
    got = lidar(q, *_rows(q, c, r, 4.0, True), angles, 10.0)[0]
    # ray 0 grazes the first disc (tangent at (2, 0)); ray pi hits the second at x = -1.5
    np.testing.assert_allclose(got[[0, 2]], [2.0, 1.5], atol=1e-9)
    np.testing.assert_allclose(got[[1, 3]], [4.0, 4.0], atol=1e-12)  # the walls
    np.testing.assert_allclose(got[4], math.sqrt(5.0) - 1.0, atol=1e-12)
    world = World(c, r, 0.0, 1, ((-4.0, -4.0), (4.0, 4.0)))
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    np.testing.assert_allclose(got, world.ray_cast(q[0], dirs, 10.0), atol=1e-9)


def test_index_candidates_give_the_same_ranges() -> None:
    rng = np.random.default_rng(3)
    half = 25.0
    c, r = _scene(rng, 600, half)
    q = _free_points(rng, c, r, half, 200)
    angles = ray_angles(24)
    full = lidar(q, *_rows(q, c, r, half, True), angles, 3.0)
    cand = ObstacleIndex(c, r, 3.0).gather(q)
    n = q.shape[0]
    walls = (np.full((n, 2), -half), np.full((n, 2), half), np.ones(n, bool))
    np.testing.assert_array_equal(lidar(q, cand.cx, cand.cy, cand.radius, cand.mask, *walls, angles, 3.0), full)


def test_chunked_batches_give_the_same_ranges(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(4)
    c, r = _scene(rng, 10, 4.0)
    q = _free_points(rng, c, r, 4.0, 50)
    angles = ray_angles(8)
    want = lidar(q, *_rows(q, c, r, 4.0, True), angles, 5.0)
    monkeypatch.setattr(lidar_module, "CHUNK", 100)
    np.testing.assert_array_equal(lidar(q, *_rows(q, c, r, 4.0, True), angles, 5.0), want)


def test_origin_inside_a_disc_reads_zero() -> None:
    q = np.array([[0.1, 0.0]])
    got = lidar(q, *_rows(q, np.zeros((1, 2)), np.array([0.5]), 3.0, True), ray_angles(4), 2.0)
    np.testing.assert_array_equal(got, np.zeros((1, 4)))


@pytest.mark.parametrize("num_rays", [0, -3, 2.5, True])
def test_bad_num_rays_names_the_field(num_rays: object) -> None:
    with pytest.raises(ValueError, match="num_rays"):
        ray_angles(num_rays)  # type: ignore[arg-type]


@pytest.mark.parametrize("max_range", [0.0, -1.0, math.inf, math.nan])
def test_bad_max_range_names_the_field(max_range: float) -> None:
    q = np.zeros((1, 2))
    with pytest.raises(ValueError, match="max_range"):
        lidar(q, *_rows(q, np.zeros((0, 2)), np.zeros(0), 3.0, True), ray_angles(4), max_range)
