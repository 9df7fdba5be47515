"""The random-scene sampler: the grid path decides as the full scan, large scenes are valid and bounded."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rantzer_envs.envs.nav import sampler
from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.scenes import forest
from rantzer_envs.scenes.placement import ZoneRaster

SPECS = [
    {"num_obstacles": 60, "half_size": 10.0},
    {"num_obstacles": 40, "half_size": 8.0, "robot_radius": 0.2, "narrow_gap_prob": 0.8},
    {"num_obstacles": 40, "half_size": 14.0, "disjoint_zones": True},
]


def zone_degrees(centers: np.ndarray, zones: np.ndarray) -> np.ndarray:
    """How many other repulsion zones (discs of radius ``zones``) each zone overlaps."""
    pairs = cKDTree(centers).query_pairs(2.0 * float(zones.max()), output_type="ndarray")
    dist = np.linalg.norm(centers[pairs[:, 0]] - centers[pairs[:, 1]], axis=1)
    touching = pairs[dist < zones[pairs[:, 0]] + zones[pairs[:, 1]]]
    return np.bincount(touching.ravel(), minlength=len(zones))


@pytest.mark.parametrize("kwargs", SPECS)
def test_grid_placement_equals_the_full_scan(kwargs: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = RandomScenes(**kwargs)
    grid = [sampler.sample_layout(np.random.default_rng(seed), spec) for seed in range(5)]
    monkeypatch.setattr(sampler, "GRID_MIN", 10**9)
    assert [sampler.sample_layout(np.random.default_rng(seed), spec) for seed in range(5)] == grid


def test_max_active_does_not_change_scenes_with_at_most_k_obstacles() -> None:
    spec = RandomScenes()
    for seed in range(20):
        assert sampler.sample_layout(np.random.default_rng(seed), spec, 8) == sampler.sample_layout(
            np.random.default_rng(seed), spec
        )


def test_2000_obstacles_are_valid_seeded_and_need_at_most_k_rows() -> None:
    spec = RandomScenes(num_obstacles=2000, half_size=50.0)
    layout = sampler.sample_layout(np.random.default_rng(3), spec, max_active=8)
    assert layout == sampler.sample_layout(np.random.default_rng(3), spec, max_active=8)
    scene = sampler.layout_scene(layout, spec)  # validates: disjoint discs, goal and start clear
    assert len(scene.obstacles) == 2000
    assert np.all(scene.betas(scene.goal) >= spec.repulsion.d) and np.all(scene.betas(layout.start) >= spec.repulsion.d)
    assert np.hypot(*np.subtract(layout.goal, layout.start)) >= spec.min_start_goal
    degrees = zone_degrees(scene.centers, scene.zone_radii())
    assert degrees.max() <= 7  # so no point lies in more than 8 zones
    # without the limit the same request does produce zones with 8 or more neighbours somewhere
    free = [sampler.sample_layout(np.random.default_rng(s), spec) for s in range(3)]
    most = max(
        zone_degrees(np.array(f.centers), np.sqrt(spec.repulsion.d + np.array(f.radii) ** 2)).max() for f in free
    )
    assert most >= 8


def test_sample_start_on_a_large_scene_equals_the_full_scan(monkeypatch: pytest.MonkeyPatch) -> None:
    scene = forest()
    arena = scene.arena
    assert arena is not None
    starts = [sampler.sample_start(np.random.default_rng(s), scene, arena, 10.0) for s in range(10)]
    for p in starts:
        assert np.all(scene.betas(p) >= scene.repulsion.d)
    monkeypatch.setattr(sampler, "GRID_MIN", 10**9)
    assert [sampler.sample_start(np.random.default_rng(s), scene, arena, 10.0) for s in range(10)] == starts


def test_zone_raster_marks_only_points_inside_a_zone() -> None:
    scene = forest()
    zones = scene.zone_radii()
    raster = ZoneRaster(scene.centers, zones, 0.25 * float(zones.min()))
    q = np.random.default_rng(1).uniform(-41.0, 41.0, (40_000, 2))
    marked = np.array([raster.inside(float(x), float(y)) for x, y in q])
    tree = cKDTree(scene.centers)
    for p in q[marked][:3000]:
        near = tree.query_ball_point(p, float(zones.max()))
        assert np.any(scene.betas(p)[near] < scene.repulsion.d)
    assert marked.mean() > 0.5  # it spares most exact tests in the forest
