"""ObstacleIndex: candidate lists are complete (brute force), sorted, bounded, and independent of M."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rantzer_envs.scenes.spatial import MAX_CELLS, SENTINEL, ObstacleIndex


def _discs(rng: np.random.Generator, m: int, half: float) -> tuple[np.ndarray, np.ndarray]:
    return rng.uniform(-half, half, (m, 2)), rng.uniform(0.05, 0.9, m)


def _surface(q: np.ndarray, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``|q_b - c_j| - r_j``, ``(B, M)``, the brute-force reference."""
    return np.sqrt(((q[:, None, :] - c[None]) ** 2).sum(axis=-1)) - r


def assert_complete(index: ObstacleIndex, q: np.ndarray, c: np.ndarray, r: np.ndarray) -> None:
    ids, mask = index.candidates(q)
    assert ids.dtype == np.int64 and ids.shape == mask.shape and ids.shape[0] == q.shape[0]
    np.testing.assert_array_equal(mask, ids >= 0)
    surface = _surface(q, c, r)
    slack = index.reach + index.cell * math.sqrt(2.0) + 1e-9
    for b in range(q.shape[0]):
        got = ids[b][mask[b]]
        assert np.all(np.diff(got) > 0), "ids ascending, no duplicates"
        assert not mask[b][got.size :].any(), "padding only at the end"
        want = np.flatnonzero(surface[b] <= index.reach)
        assert set(want.tolist()) <= set(got.tolist()), f"row {b}: missed {set(want) - set(got)}"
        assert np.all(surface[b, got] <= slack), "extra candidates lie within one cell diagonal of reach"


@pytest.mark.parametrize(
    ("m", "half", "reach", "cell"),
    [(1, 1.0, 1.0, None), (50, 5.0, 1.4, None), (3000, 40.0, 1.4, 0.5), (400, 10.0, 0.0, None), (200, 10.0, 6.0, 2.0)],
)
def test_candidates_cover_every_disc_within_reach(m: int, half: float, reach: float, cell: float | None) -> None:
    rng = np.random.default_rng(m)
    c, r = _discs(rng, m, half)
    index = ObstacleIndex(c, r, reach, cell=cell)
    q = rng.uniform(-half - 3.0, half + 3.0, (300, 2))  # some off the grid
    q[:20] = c[:20] + r[:20, None] * np.array([1.0, 0.0]) + [reach, 0.0]  # exactly at distance reach (if M >= 20)
    assert_complete(index, q[: max(20, min(300, 20 + m))], c, r)


@given(
    st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(0.0, 2.0)), min_size=0, max_size=30),
    st.floats(0.0, 3.0),
    st.floats(0.05, 4.0),
    st.lists(st.tuples(st.floats(-9, 9), st.floats(-9, 9)), min_size=1, max_size=8),
)
def test_candidates_complete_on_arbitrary_discs(
    discs: list[tuple[float, float, float]], reach: float, cell: float, points: list[tuple[float, float]]
) -> None:
    c = np.array([d[:2] for d in discs], dtype=np.float64).reshape(-1, 2)
    r = np.array([d[2] for d in discs], dtype=np.float64)
    index = ObstacleIndex(c, r, reach, cell=cell)
    assert_complete(index, np.array(points, dtype=np.float64), c, r)


def test_gather_pads_with_a_far_disc() -> None:
    c = np.array([[0.0, 0.0], [3.0, 0.0], [0.5, 0.4]])
    r = np.array([0.5, 0.2, 0.1])
    index = ObstacleIndex(c, r, 1.0, cell=0.5)
    got = index.gather(np.array([[0.0, 1.2], [3.0, 1.0], [20.0, 20.0]]))
    assert got.ids.shape[1] >= 2
    np.testing.assert_array_equal(got.ids[0][got.mask[0]], [0, 2])
    np.testing.assert_array_equal(got.ids[1][got.mask[1]], [1])
    assert not got.mask[2].any()
    np.testing.assert_array_equal(got.cx[got.mask], c[got.ids[got.mask], 0])
    np.testing.assert_array_equal(got.radius[got.mask], r[got.ids[got.mask]])
    assert np.all(got.cx[~got.mask] == SENTINEL) and np.all(got.radius[~got.mask] == 0.0)


def test_empty_index_and_empty_query() -> None:
    index = ObstacleIndex(np.zeros((0, 2)), np.zeros(0), 1.0)
    ids, mask = index.candidates(np.array([[0.0, 0.0], [5.0, 5.0]]))
    assert ids.shape == (2, 0) and mask.shape == (2, 0)
    ids, mask = ObstacleIndex([[0.0, 0.0]], [1.0], 1.0).candidates(np.zeros((0, 2)))
    assert ids.shape[0] == 0


def test_candidate_count_does_not_grow_with_the_map() -> None:
    """At a fixed obstacle density the longest candidate list stays the same while M grows 100x."""
    widths = []
    for m in (100, 10_000):
        rng = np.random.default_rng(0)
        half = math.sqrt(m) / 2.0  # one disc per unit area
        c, r = _discs(rng, m, half)
        widths.append(ObstacleIndex(c, r, 1.4).max_candidates)
    assert widths[1] <= 1.5 * widths[0] + 10
    assert widths[1] < 80


def test_sparse_huge_map_stays_small() -> None:
    index = ObstacleIndex([[0.0, 0.0], [1e6, 1e6]], [0.5, 0.5], 1.0)
    assert index.shape[0] * index.shape[1] <= MAX_CELLS + 2 * max(index.shape)
    assert_complete(
        index,
        np.array([[0.0, 1.4], [1e6 + 1.4, 1e6], [5e5, 5e5]]),
        np.array([[0.0, 0.0], [1e6, 1e6]]),
        np.array([0.5, 0.5]),
    )


def test_non_finite_query_points_get_no_candidates() -> None:
    index = ObstacleIndex([[0.0, 0.0]], [1.0], 1.0)
    _, mask = index.candidates(np.array([[np.nan, 0.0], [0.0, 0.0]]))
    assert not mask[0].any() and mask[1].any()


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (([[0.0, 0.0]], [1.0, 2.0], 1.0), "radii"),
        (([[0.0, np.nan]], [1.0], 1.0), "centers"),
        (([[0.0, 0.0]], [-1.0], 1.0), "radii"),
        (([[0.0, 0.0]], [1.0], -1.0), "reach"),
        (([[0.0, 0.0]], [1.0], math.inf), "reach"),
    ],
)
def test_bad_input_names_the_field(args: tuple, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ObstacleIndex(*args)


def test_bad_cell_names_the_field() -> None:
    with pytest.raises(ValueError, match="cell"):
        ObstacleIndex([[0.0, 0.0]], [1.0], 1.0, cell=0.0)


def test_near_xy_equals_the_batched_gather() -> None:
    rng = np.random.default_rng(5)
    c, r = _discs(rng, 500, 10.0)
    index = ObstacleIndex(c, r, 1.2)
    q = rng.uniform(-12.0, 12.0, (200, 2))
    q[0] = [np.nan, 0.0]
    cand = index.gather(q)
    for b in range(q.shape[0]):
        for _ in range(2):  # the second call hits the cache
            near = index.near_xy(float(q[b, 0]), float(q[b, 1]))
            m = cand.mask[b]
            assert near == list(zip(cand.cx[b, m].tolist(), cand.cy[b, m].tolist(), cand.radius[b, m].tolist()))


def test_gather_slots_is_the_transposed_gather() -> None:
    rng = np.random.default_rng(4)
    index = ObstacleIndex(rng.uniform(-5.0, 5.0, (300, 2)), rng.uniform(0.1, 0.3, 300), 0.8)
    q = rng.uniform(-6.0, 6.0, (64, 2))
    g = index.gather(q)
    got = index.gather_slots(q)
    assert all(a.shape == (g.cx.shape[1], 64) and a.flags.c_contiguous for a in got)
    for value, want in zip(got, (g.cx, g.cy, g.radius)):
        np.testing.assert_array_equal(value, want.T)


@pytest.mark.parametrize("tabulated", [True, False])
def test_slot_candidates_follow_the_robots_as_gather_slots(monkeypatch: pytest.MonkeyPatch, tabulated: bool) -> None:
    """Kept per robot and re-gathered when it changes cell (all rows or some): always the discs of its cell,
    padded to C_max with the far-away disc (the per-cell field table and the id path alike)."""
    from rantzer_envs.world import candidates

    if not tabulated:
        monkeypatch.setattr(candidates, "FIELD_TABLE_BYTES", 0)
    rng = np.random.default_rng(5)
    c, r = _discs(rng, 400, 12.0)
    index = ObstacleIndex(c, r, 1.0)
    slots = candidates.SlotCandidates(index, 64)
    q = rng.uniform(-12.0, 12.0, (64, 2))
    width = index.max_candidates

    def check() -> None:
        cx, cy, radius = index.gather_slots(q)
        pad = width - cx.shape[0]
        np.testing.assert_array_equal(slots.cx, np.pad(cx, ((0, pad), (0, 0)), constant_values=SENTINEL))
        np.testing.assert_array_equal(slots.cy, np.pad(cy, ((0, pad), (0, 0)), constant_values=SENTINEL))
        np.testing.assert_array_equal(slots.radius, np.pad(radius, ((0, pad), (0, 0))))
        np.testing.assert_array_equal(slots.r2, slots.radius * slots.radius)

    slots.update(q)
    check()
    for step in range(30):
        q = q + rng.uniform(-0.4, 0.4, q.shape)
        if step % 3 == 0:  # only some rows moved (e.g. those put back where they were)
            rows = np.flatnonzero(rng.random(64) < 0.5)
            slots.update(q[rows], rows)
            q_all = q.copy()
            stale = np.setdiff1d(np.arange(64), rows)
            slots.update(q_all[stale], stale)
        else:
            slots.update(q)
        check()


@given(
    n=st.integers(0, 120),
    half=st.floats(0.5, 20.0),
    reach=st.floats(0.05, 3.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_close_pairs_are_the_brute_force_pairs_in_lexicographic_order(
    n: int, half: float, reach: float, seed: int
) -> None:
    """The formation's broad phase: exactly the pairs i < j with |p_i - p_j|^2 <= reach^2 (duplicates of a
    point included), sorted, from the grid."""
    from rantzer_envs.scenes.spatial import close_pairs

    rng = np.random.default_rng(seed)
    p = rng.uniform(-half, half, (n, 2))
    if n > 3:
        p[1] = p[0]  # coincident points are a pair at any reach
    got = close_pairs(p, reach)
    i, j = np.triu_indices(n, 1)
    d = p[i] - p[j]
    keep = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] <= reach * reach
    want = np.stack([i[keep], j[keep]], axis=1).astype(np.int64)
    assert got.dtype == np.int64 and got.shape == (want.shape[0], 2)
    np.testing.assert_array_equal(got, want)


def test_disc_cell_table_lists_exactly_the_discs_within_the_limit_of_each_cell() -> None:
    """The one grid construction: per cell the discs whose distance to the closed square is within the limit,
    ascending, -1 padded, the last row empty; counts per row."""
    from rantzer_envs.scenes.spatial import disc_cell_table

    rng = np.random.default_rng(11)
    c = rng.uniform(0.0, 10.0, (60, 2))
    limit = rng.uniform(0.1, 1.5, 60)
    origin, cell, shape = np.array([0.0, 0.0]), 0.7, (15, 15)
    table, counts = disc_cell_table(c, limit, limit, origin, cell, shape)
    assert table.shape[0] == 15 * 15 + 1 and counts.shape == (15 * 15 + 1,) and counts[-1] == 0
    for ix in range(15):
        for iy in range(15):
            lo = origin + cell * np.array([ix, iy])
            gap = np.maximum(np.maximum(lo - c, c - lo - cell), 0.0)
            want = np.flatnonzero((gap * gap).sum(axis=1) <= limit * limit)
            row = table[ix * 15 + iy]
            np.testing.assert_array_equal(row[row >= 0], want)
            assert counts[ix * 15 + iy] == want.size and np.all(row[want.size :] == -1)
