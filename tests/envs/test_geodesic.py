"""The geodesic distance of the ``progress_metric="geodesic"`` reward, against closed forms."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from rantzer_envs.envs.nav.geodesic import GeodesicGrid

ARENA = ((-5.0, -5.0), (5.0, 5.0))


def around_disc(p: np.ndarray, g: np.ndarray, c: np.ndarray, r: float) -> float:
    """Length of the shortest path from ``p`` to ``g`` around the disc ``(c, r)`` (tangent, arc, tangent)."""
    a, b = np.linalg.norm(p - c), np.linalg.norm(g - c)
    theta = math.acos(np.dot(p - c, g - c) / (a * b))
    wrap = theta - math.acos(r / a) - math.acos(r / b)
    if wrap <= 0:  # the straight segment clears the disc
        return float(np.linalg.norm(p - g))
    return math.sqrt(a * a - r * r) + math.sqrt(b * b - r * r) + r * wrap


def test_open_space_is_the_octile_bound_of_the_straight_line() -> None:
    grid = GeodesicGrid(ARENA, 0.1)
    goal = np.array([0.3, -1.2])
    field = grid.field(np.zeros((0, 2)), [], goal)
    q = np.random.default_rng(0).uniform(-4.9, 4.9, (2000, 2))
    q = q[np.linalg.norm(q - goal, axis=1) > 0.5]
    straight = np.linalg.norm(q - goal, axis=1)
    got = grid.lookup(field, q, goal)
    assert (got >= straight * (1.0 - 1e-12)).all()
    # octile grid paths are < 8.3% long; the last leg from the grid to the point adds less than a cell
    assert (got <= math.sqrt(4 - 2 * math.sqrt(2)) * straight + grid.h).all()


def test_behind_a_disc_it_is_the_tangent_arc_path() -> None:
    grid = GeodesicGrid(ARENA, 0.05)
    c, r = np.array([0.0, 0.0]), 1.0
    goal = np.array([3.0, 0.2])
    field = grid.field(c[None], [r], goal)
    for p in ([-3.0, 0.0], [-2.0, 1.0], [-1.5, -1.5], [0.0, -2.5]):
        pt = np.array(p)
        exact = around_disc(pt, goal, c, r)
        got = float(grid.lookup(field, pt[None], goal)[0])
        assert exact * (1 - 1e-9) <= got <= exact * 1.09, (p, got, exact)
        assert got > np.linalg.norm(pt - goal) + 0.05 or exact - np.linalg.norm(pt - goal) < 0.05


def test_scalar_and_batched_lookups_agree_and_unreachable_nodes_rank_last() -> None:
    grid = GeodesicGrid(ARENA, 0.1)
    env = gym.make("RantzerNav-v0")
    env.reset(seed=4)
    scene = env.unwrapped.scene
    field = grid.field(scene.centers, scene.inflated_radii, scene.goal)
    q = np.random.default_rng(1).uniform(-5, 5, (300, 2))
    goal = tuple(scene.goal)
    batched = grid.lookup(field, q, scene.goal)
    scalar = [grid.distance(field, float(x), float(y), goal) for x, y in q]
    np.testing.assert_allclose(scalar, batched, rtol=0, atol=1e-12)
    inside = np.zeros(grid.size, dtype=bool)
    for (cx, cy), rk in zip(scene.centers, scene.inflated_radii):
        inside |= np.hypot(grid.nodes[:, 0] - cx, grid.nodes[:, 1] - cy) <= rk
    assert inside.any() and field[inside].min() > field[~inside].max()


def test_bad_resolution_names_the_field() -> None:
    with pytest.raises(ValueError, match="geodesic_resolution"):
        GeodesicGrid(ARENA, 0.0)
    with pytest.raises(ValueError, match="geodesic_resolution"):
        GeodesicGrid(ARENA, 20.0)
    with pytest.raises(ValueError, match="progress_metric='manhattan': must be one of"):
        gym.make("RantzerNav-v0", progress_metric="manhattan")


def test_progress_terms_telescope_to_the_geodesic_decrease() -> None:
    env = gym.make("RantzerNav-v0", scene="gap-trap", progress_metric="geodesic")
    env.reset(seed=0)
    u = env.unwrapped
    grid = GeodesicGrid(u.arena, u.config.geodesic_resolution)
    scene = u.scene
    field = grid.field(scene.centers, scene.inflated_radii, scene.goal)
    start = grid.distance(field, *u.position.tolist(), tuple(scene.goal))
    total = 0.0
    rng = np.random.default_rng(0)
    for _ in range(40):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        total += info["reward_terms"]["progress"]
        if term or trunc:
            break
    end = grid.distance(field, *u.position.tolist(), tuple(scene.goal))
    assert total == pytest.approx(start - end, abs=1e-9)
    # gap-trap: the goal straight across the narrow gap, the geodesic path around the pair is longer
    assert start > np.linalg.norm(np.asarray(scene.start) - scene.goal) + 0.1
