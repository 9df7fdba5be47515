"""``geodesic_clearance``: the geodesic progress term keeps a distance from surfaces and closes narrow gaps."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from rantzer_envs.envs.nav.geodesic import GeodesicGrid

ARENA = ((-5.0, -5.0), (5.0, 5.0))
GOAL = np.array([3.0, 0.0])
#: Two unit discs with a surface gap of 0.1 on the segment from (-3, 0) to the goal.
PAIR = np.array([[0.0, 1.05], [0.0, -1.05]])


def test_a_narrow_gap_is_closed_and_the_path_goes_around() -> None:
    start = np.array([[-3.0, 0.0]])
    open_grid, clear_grid = GeodesicGrid(ARENA, 0.1), GeodesicGrid(ARENA, 0.1, clearance=0.2)
    through = float(open_grid.lookup(open_grid.field(PAIR, [1.0, 1.0], GOAL), start, GOAL)[0])
    around = float(clear_grid.lookup(clear_grid.field(PAIR, [1.0, 1.0], GOAL), start, GOAL)[0])
    assert through < 6.1  # straight through the 0.1 gap (6 long)
    # around the pair keeping 0.2 from the surfaces: at least the tangent path around a disc of radius 2.25
    # (the pair's hull grown by the clearance) from 3 to 3 units away
    hull = 2.05 + 0.2
    wrap = math.pi - 2 * math.acos(hull / 3.0)
    assert around >= 2 * math.sqrt(9 - hull * hull) + hull * wrap - 0.1
    assert around > through + 1.0


def test_zero_clearance_is_the_plain_field() -> None:
    centers = np.array([[1.0, 1.0], [-2.0, 0.5], [0.5, -2.5]])
    radii = [0.6, 0.9, 0.4]
    plain = GeodesicGrid(ARENA, 0.1).field(centers, radii, GOAL)
    zero = GeodesicGrid(ARENA, 0.1, clearance=0.0).field(centers, radii, GOAL)
    np.testing.assert_array_equal(plain, zero)


def test_the_field_stays_finite_and_ordered_in_the_band() -> None:
    grid = GeodesicGrid(ARENA, 0.1, clearance=0.3)
    field = grid.field(PAIR, [1.0, 1.0], GOAL)
    inside = np.zeros(grid.size, dtype=bool)
    band = np.zeros(grid.size, dtype=bool)
    for cx, cy in PAIR:
        r = np.hypot(grid.nodes[:, 0] - cx, grid.nodes[:, 1] - cy)
        inside |= r <= 1.0
        band |= (r > 1.0) & (r <= 1.3)
    band &= ~inside
    # band nodes take a reachable distance (below every node inside a disc), at most the nearest clear node's
    # distance plus the clearance and a cell diagonal
    assert np.isfinite(field).all() and field[band].max() < field[inside].min()
    q = np.array([[-1.05, 1.05], [1.05, -1.05]])  # just outside the surfaces, in the band
    got = grid.lookup(field, q, GOAL)
    straight = np.linalg.norm(q - GOAL, axis=1)
    assert (got >= straight - 1e-9).all() and (got < straight + 4.0).all()


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_bad_clearance_names_the_field(bad: float) -> None:
    with pytest.raises(ValueError, match="geodesic_clearance"):
        gym.make("RantzerNav-v1", progress_metric="geodesic", geodesic_clearance=bad)
    with pytest.raises(ValueError, match="geodesic_clearance"):
        GeodesicGrid(ARENA, 0.1, clearance=bad)


def test_single_and_batched_envs_share_the_clearance() -> None:
    kw = {"progress_metric": "geodesic", "geodesic_clearance": 0.2, "random_scenes": {"narrow_gap_prob": 0.8}}
    batched = gym.make_vec("RantzerNav-v1", num_envs=3, vectorization_mode="vector_entry_point", **kw)
    singles = [gym.make("RantzerNav-v1", **kw) for _ in range(3)]
    batched.reset(seed=7)
    for i, env in enumerate(singles):
        env.reset(seed=7 + i)
    rng = np.random.default_rng(0)
    for _ in range(60):
        a = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        _, rewards, term, trunc, _ = batched.step(a)
        for i, env in enumerate(singles):
            _, r, t, tr, _ = env.step(a[i])
            assert r == pytest.approx(float(rewards[i]), abs=1e-12)
            assert (t, tr) == (bool(term[i]), bool(trunc[i]))
            if t or tr:
                env.reset()
        if (term | trunc).any():
            break
