"""Local sensing: the K nearest obstacles in range (brute force), the active-zone rule, and the walls."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.scenes.spatial import ObstacleIndex
from rantzer_envs.world.row_sort import nearest_first
from rantzer_envs.world.scalar import SCALAR
from rantzer_envs.world.sensing import (
    Sensed,
    sense_local_xy,
    sense_table,
    sense_table_xy,
)
from rantzer_envs.world.walls import sense_walls, sense_walls_xy, wall_clearance, wall_rows

D = 1.0  # the repulsion zone parameter of Figure 1


def reference_table(
    q: np.ndarray, c: np.ndarray, r: np.ndarray, k: int, s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Brute force, row by row: offsets, radii, mask ``(B, K, ...)`` and counts, ties by obstacle id."""
    n = q.shape[0]
    offset, rad, mask = np.zeros((n, k, 2)), np.zeros((n, k)), np.zeros((n, k), dtype=bool)
    count = np.zeros(n, dtype=np.int64)
    for b in range(n):
        dx, dy = c[:, 0] - q[b, 0], c[:, 1] - q[b, 1]
        surface = np.sqrt(dx * dx + dy * dy) - r
        inside = np.flatnonzero(surface <= s)
        count[b] = inside.size
        order = inside[np.argsort(surface[inside], kind="stable")][:k]
        offset[b, : order.size] = c[order] - q[b]
        rad[b, : order.size] = r[order]
        mask[b, : order.size] = True
    return offset, rad, mask, count


def _scene(rng: np.random.Generator, m: int, half: float) -> tuple[np.ndarray, np.ndarray]:
    """``m`` discs on a jittered grid (disjoint, radius 0.1-0.4) in ``[-half, half]^2``."""
    side = math.ceil(math.sqrt(m))
    g = np.linspace(-half, half, side)
    c = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)[:m] + rng.uniform(-0.05, 0.05, (m, 2))
    return c, rng.uniform(0.1, 0.4, m)


def _fields(sensed: Sensed) -> tuple[np.ndarray, ...]:
    return sensed.offset, sensed.radius, sensed.mask, sensed.count


def _all_candidates(q: np.ndarray, c: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, ...]:
    n = q.shape[0]
    return np.tile(c[:, 0], (n, 1)), np.tile(c[:, 1], (n, 1)), np.tile(r, (n, 1)), np.ones((n, r.size), dtype=bool)


@pytest.mark.parametrize(("m", "k", "s"), [(0, 8, 1.0), (1, 1, 2.0), (9, 8, 0.4), (60, 8, 0.3), (400, 16, 0.5)])
def test_table_equals_brute_force(m: int, k: int, s: float) -> None:
    rng = np.random.default_rng(m + k)
    c, r = _scene(rng, m, 4.0)
    q = rng.uniform(-4.5, 4.5, (200, 2))
    want = reference_table(q, c, r, k, s)
    # with d = 0 nothing is active, so truncation to K is always allowed here
    got = sense_table(q, *_all_candidates(q, c, r), k, s, 0.0)
    for value, ref in zip(_fields(got), want):
        np.testing.assert_array_equal(value, ref)
    if m:
        dx, dy = c[None, :, 0] - q[:, None, 0], c[None, :, 1] - q[:, None, 1]
        surface = np.sqrt(dx * dx + dy * dy) - r
        clear = np.where(surface <= s, surface, np.inf).min(axis=1)  # the nearest in range
        np.testing.assert_array_equal(got.clearance, clear)
        index = ObstacleIndex(c, r, s)  # the index's candidates give the same table
        cand = index.gather(q)
        for value, ref in zip(_fields(sense_table(q, cand.cx, cand.cy, cand.radius, cand.mask, k, s, 0.0)), want):
            np.testing.assert_array_equal(value, ref)
    for b in range(0, q.shape[0], 7):  # the scalar twin
        rows, count, clear_b = sense_table_xy(float(q[b, 0]), float(q[b, 1]), zip(c[:, 0], c[:, 1], r), k, s, 0.0)
        assert count == want[3][b]
        assert clear_b == (got.clearance[b] if m else math.inf)
        n_rows = int(want[2][b].sum())
        assert len(rows) == n_rows
        if n_rows:
            np.testing.assert_array_equal(np.array(rows)[:, :2], want[0][b, :n_rows])
            np.testing.assert_array_equal(np.array(rows)[:, 2], want[1][b, :n_rows])


def test_b1_matches_scalar_and_ties_break_by_id() -> None:
    c = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -3.0]])  # three at the same distance
    r = np.array([0.5, 0.5, 0.5, 0.5])
    q = np.zeros((1, 2))
    got = sense_table(q, *_all_candidates(q, c, r), 2, 1.0, 0.0)
    np.testing.assert_array_equal(got.offset[0], [[1.0, 0.0], [0.0, 1.0]])
    assert got.count[0] == 3 and got.mask[0].all()
    rows, count, _ = sense_table_xy(0.0, 0.0, zip(c[:, 0], c[:, 1], r), 2, 1.0, 0.0)
    assert rows == [(1.0, 0.0, 0.5), (0.0, 1.0, 0.5)] and count == 3


def test_dropping_inactive_obstacles_is_allowed() -> None:
    """Twelve discs in range, only the two nearest with active repulsion: K = 2 keeps both, no error."""
    angles = np.linspace(0, 2 * np.pi, 10, endpoint=False)
    far = np.stack([2.0 * np.cos(angles), 2.0 * np.sin(angles)], axis=1)
    c = np.vstack([[[0.8, 0.0], [-0.8, 0.0]], far])
    r = np.full(12, 0.5)  # beta = 0.64 - 0.25 < 1 for the near two, 4 - 0.25 > 1 for the ring
    q = np.zeros((1, 2))
    got = sense_table(q, *_all_candidates(q, c, r), 2, 3.0, D)
    assert got.count[0] == 12 and got.mask[0].all()
    np.testing.assert_allclose(np.sort(got.offset[0, :, 0]), [-0.8, 0.8])
    rows, count, _ = sense_table_xy(0.0, 0.0, zip(c[:, 0], c[:, 1], r), 2, 3.0, D)
    assert count == 12 and len(rows) == 2


def test_too_many_active_zones_name_k_count_and_position() -> None:
    c = np.array([[0.8, 0.0], [-0.8, 0.0], [0.0, 0.9], [0.0, 3.0]])
    r = np.full(4, 0.5)  # three active at the origin
    q = np.array([[5.0, 5.0], [0.0, 0.0]])
    cand = _all_candidates(q, c, r)
    message = r"max_obstacles=2: 4 obstacles .* q=\(0, 0\) and 3 of them have active repulsion"
    with pytest.raises(ValueError, match=message):
        sense_table(q, *cand, 2, 3.0, D)
    with pytest.raises(ValueError, match=message):
        sense_table_xy(0.0, 0.0, zip(c[:, 0], c[:, 1], r), 2, 3.0, D)
    assert sense_table(q, *cand, 3, 3.0, D).count.tolist() == [0, 4]  # K = 3 holds them


@pytest.mark.parametrize("k", [0, -1, 1.5, True])
def test_bad_k_names_the_field(k: object) -> None:
    q = np.zeros((1, 2))
    with pytest.raises(ValueError, match="max_obstacles"):
        sense_table(q, np.zeros((1, 1)), np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1), bool), k, 1.0, D)  # type: ignore[arg-type]


def assert_stable_argsort(key: np.ndarray) -> None:
    """``nearest_first`` gives flat indices: row ``b`` holds ``b * C + column``."""
    n, c = key.shape
    want = np.argsort(key, axis=1, kind="stable") + c * np.arange(n)[:, None]
    np.testing.assert_array_equal(nearest_first(key), want)


@given(
    st.lists(
        st.lists(st.sampled_from([-np.inf, -2.0, -0.5, 0.0, 0.3, 0.3, 1e-300, 2.5, np.inf]), min_size=1, max_size=20),
        min_size=1,
        max_size=6,
    )
)
def test_nearest_first_is_a_stable_argsort(rows: list[list[float]]) -> None:
    width = max(len(row) for row in rows)
    key = np.array([row + [np.inf] * (width - len(row)) for row in rows])
    assert_stable_argsort(key)


def test_nearest_first_keys_differing_in_the_lowest_bits() -> None:
    base = 1.0
    key = np.array([[np.nextafter(base, 2.0), base, np.nextafter(np.nextafter(base, 2.0), 2.0), base]])
    assert_stable_argsort(key)
    rng = np.random.default_rng(0)
    key = rng.uniform(-1, 1, (500, 33))
    assert_stable_argsort(key)


def reference_walls(
    q: np.ndarray, lo: np.ndarray, hi: np.ndarray, s: float, rho: float
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest points of the four wall segments by dense sampling refined by projection."""
    corners = [
        ((lo[0], lo[1]), (lo[0], hi[1])),
        ((hi[0], lo[1]), (hi[0], hi[1])),
        ((lo[0], lo[1]), (hi[0], lo[1])),
        ((lo[0], hi[1]), (hi[0], hi[1])),
    ]
    off = np.zeros((4, 2))
    mask = np.zeros(4, dtype=bool)
    for w, (a, b) in enumerate(corners):
        a, b = np.array(a), np.array(b)
        t = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        p = a + t * (b - a)
        if np.hypot(*(p - q)) - rho <= s:
            off[w], mask[w] = p - q, True
    return off, mask


@pytest.mark.parametrize("rho", [0.0, 0.3])
def test_walls_are_the_nearest_points_of_the_four_segments(rho: float) -> None:
    rng = np.random.default_rng(1)
    lo, hi = np.array([-3.0, -2.0]), np.array([4.0, 1.0])
    q = rng.uniform(lo + rho, hi - rho, (300, 2))
    q[0] = [-3.0 + rho + 1.0, -2.0 + rho + 0.5]  # near a corner
    s = 1.2
    n = q.shape[0]
    got, mask = sense_walls(q, np.tile(lo, (n, 1)), np.tile(hi, (n, 1)), np.ones(n, dtype=bool), s, rho)
    for b in range(n):
        off, m = reference_walls(q[b], lo, hi, s, rho)
        np.testing.assert_array_equal(mask[b], m)
        np.testing.assert_allclose(got[b], off, atol=1e-12)
        flat, m_xy = sense_walls_xy(float(q[b, 0]), float(q[b, 1]), ((-3.0, -2.0), (4.0, 1.0)), s, rho)
        assert m_xy == mask[b].tolist()
        np.testing.assert_array_equal(np.array(flat).reshape(4, 2), got[b])
    assert mask.any() and not mask.all()


def test_no_arena_masks_every_wall() -> None:
    q = np.zeros((2, 2))
    off, mask = sense_walls(q, -np.ones((2, 2)), np.ones((2, 2)), np.array([False, True]), 5.0)
    assert not mask[0].any() and mask[1].all()
    assert np.all(off[0] == 0.0)
    assert sense_walls_xy(0.0, 0.0, None, 5.0) == ([0.0] * 8, [False] * 4)


def test_slot_major_views_give_the_same_table() -> None:
    """Transposed ``(C, B)`` tables (the batched env's slot-major layout) are read as ``(B, C)``."""
    rng = np.random.default_rng(7)
    c, r = _scene(rng, 30, 3.0)
    q = rng.uniform(-3.5, 3.5, (50, 2))
    cand = _all_candidates(q, c, r)
    slot_major = [np.ascontiguousarray(a.T).T for a in cand]
    assert not slot_major[0].flags.c_contiguous
    want = sense_table(q, *cand, 8, 0.5, 0.0)
    got = sense_table(q, *slot_major, 8, 0.5, 0.0)
    for value, ref in zip(_fields(got), _fields(want)):
        np.testing.assert_array_equal(value, ref)


@pytest.mark.parametrize("rho", [0.0, 0.3])
def test_wall_rows_equal_the_scalar_walls_inside_and_outside_the_arena(rho: float) -> None:
    """The batched wall rows (straight across inside the arena, the segments' nearest points outside)."""
    rng = np.random.default_rng(3)
    arena = ((-3.0, -2.0), (4.0, 1.0))
    q = rng.uniform(-6.0, 6.0, (500, 2))
    n = q.shape[0]
    got = wall_rows(q, np.tile(arena[0], (n, 1)), np.tile(arena[1], (n, 1)), 1.5, np.full(n, rho))
    for b in range(n):
        flat, mask = sense_walls_xy(float(q[b, 0]), float(q[b, 1]), arena, 1.5, rho)
        np.testing.assert_array_equal(got[b], np.column_stack((np.array(flat).reshape(4, 2), mask)))


@pytest.mark.parametrize(("m", "k"), [(0, 8), (8, 8), (30, 3), (60, 8)])
def test_sense_local_xy_is_the_table_the_walls_and_the_clearance(m: int, k: int) -> None:
    """The single env's fused sensing equals sense_table_xy + sense_walls_xy + wall_clearance, encoded."""
    rng = np.random.default_rng(m + k)
    c, r = _scene(rng, m, 2.5)
    arena = ((-3.0, -3.0), (3.0, 3.0))
    layout = NavObservationLayout("table", max_obstacles=k, walls=True)
    for x, y in rng.uniform(-2.9, 2.9, (100, 2)).tolist():
        obstacles = list(zip(c[:, 0].tolist(), c[:, 1].tolist(), r.tolist()))
        try:
            rows, count, clear_o = sense_table_xy(x, y, obstacles, k, 0.6, D)
        except ValueError as err:
            with pytest.raises(ValueError, match="max_obstacles"):
                sense_local_xy([], x, y, obstacles, k, 0.6, D, arena, 0.1)
            assert "max_obstacles" in str(err)
            continue
        walls, mask = sense_walls_xy(x, y, arena, 0.6, 0.1)
        want = layout.encode_xy(0.5, -0.5, rows, walls, mask)
        buf = [0.5, -0.5]
        got_count, got_clear = sense_local_xy(buf, x, y, obstacles, k, 0.6, D, arena, 0.1)
        np.testing.assert_array_equal(np.array(buf, dtype=np.float32), want)
        wall = wall_clearance(x, y, -3.0, -3.0, 3.0, 3.0, 0.1, SCALAR)
        assert got_count == count and got_clear == min(wall, clear_o, 0.6)
