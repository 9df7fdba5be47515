"""The swept contact along the unicycle's arc (:func:`rantzer_envs.world.contact.arc_contact_time`): exact
and never inside, against a fine sampling of the arc; the straight-line sweep at ``omega = 0``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rantzer_envs.core.kinematics import unicycle_motion
from rantzer_envs.world.contact import arc_contact_time, first_contact, smallest_root

LO, HI = np.array([-1.5, -1.5]), np.array([1.5, 1.5])


def _gap(q: np.ndarray, centers: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Smallest clearance of the points ``q`` ``(T, 2)`` to the discs and the box."""
    disc = (np.linalg.norm(q[:, None, :] - centers, axis=2) - rho).min(axis=1)
    return np.minimum(disc, np.minimum(HI - q, q - LO).min(axis=1))


@given(
    seed=st.integers(0, 2**32 - 1),
    v=st.floats(-2.0, 2.0),
    omega=st.one_of(st.just(0.0), st.floats(-1e-9, 1e-9), st.floats(-12.0, 12.0)),
    theta=st.floats(-np.pi, np.pi),
)
def test_first_contact_on_the_arc_is_exact_and_never_inside(seed: int, v: float, omega: float, theta: float) -> None:
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-1.6, 1.6, (4, 2))
    rho = rng.uniform(0.05, 0.6, 4)
    start = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), theta])
    keep = np.linalg.norm(centers - start[:2], axis=1) > rho + 1e-3
    centers, rho = centers[keep], rho[keep]
    t = arc_contact_time(start[None], np.array([v]), np.array([omega]), 1.0, centers, rho, LO, HI)[0]
    assert 0.0 <= t <= 1.0
    path = unicycle_motion(start, v, omega, np.linspace(0.0, t, 4001))[:, :2]
    assert _gap(path, centers, rho).min() >= -1e-9  # never inside before the contact
    if t < 1.0:  # the contact is a touch, not a conservative stop
        assert abs(_gap(path[-1:], centers, rho)[0]) <= 1e-9


def test_straight_line_equals_first_contact() -> None:
    rng = np.random.default_rng(11)
    states = np.column_stack([rng.uniform(-0.3, 0.3, (200, 2)), rng.uniform(-np.pi, np.pi, 200)])
    v = rng.uniform(0.0, 3.0, 200)
    centers = np.array([[1.0, 0.2], [-0.4, 1.1], [0.2, -1.0]])
    rho = np.array([0.3, 0.4, 0.35])
    t = arc_contact_time(states, v, np.zeros(200), 1.0, centers, rho, LO - 10, HI + 10)
    delta = v[:, None] * np.column_stack([np.cos(states[:, 2]), np.sin(states[:, 2])])
    expect = np.ones(200)
    for k in range(3):
        m = states[:, :2] - centers[k]
        hit, tk = first_contact(-(m * delta).sum(1), (delta * delta).sum(1), (m * m).sum(1) - rho[k] ** 2)
        np.minimum.at(expect, hit, tk)
    np.testing.assert_allclose(t, np.minimum(expect, 1.0), rtol=1e-12, atol=0)
    assert np.any(t < 1.0) and np.any(t == 1.0)


def test_a_full_circle_inside_the_box_touches_nothing() -> None:
    t = arc_contact_time(
        np.zeros((1, 3)), np.array([0.5]), np.array([2 * np.pi]), 3.0, np.array([[1.0, 1.0]]), np.array([0.1]), LO, HI
    )
    assert t[0] == 3.0
    # and a circle through a disc behind the start is met late in the turn (swept in pieces)
    t = arc_contact_time(
        np.zeros((1, 3)), np.array([0.5]), np.array([2.0]), 4.0, np.array([[-0.3, 0.2]]), np.array([0.1]), LO, HI
    )
    assert 1.5 < t[0] < np.pi


def test_smallest_root() -> None:
    s = smallest_root(
        np.array([1.0, 1.0, -1.0, 1.0, 0.0]), np.array([3.0, -1.0, -1.0, 1.0, 1.0]), np.array([8.0, 1.0, 3.0, 2.0, 4.0])
    )
    np.testing.assert_allclose(s, [2.0, np.inf, 3.0, np.inf, 2.0])


def test_the_geometry_sweep_equals_the_dense_arc_sweep() -> None:
    from rantzer_envs.world.contact import Discs, geometry, sweep_arc_geometry

    rng = np.random.default_rng(21)
    n, m = 300, 6
    centers = rng.uniform(-1.5, 1.5, (n, m, 2))
    rho = rng.uniform(0.05, 0.4, (n, m))
    state = np.column_stack([rng.uniform(-0.3, 0.3, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    far = np.linalg.norm(centers - state[:, None, :2], axis=2) <= rho  # a start inside: move the disc away
    centers[far] = 50.0
    v = rng.uniform(-3.0, 3.0, n)
    omega = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(-25.0, 25.0, n))  # some turn more than pi / 2
    slot = Discs(centers[..., 0].T.copy(), centers[..., 1].T.copy(), rho.T.copy(), (rho**2).T.copy())
    lo, hi = np.broadcast_to(LO, (n, 2)), np.broadcast_to(HI, (n, 2))
    alpha = sweep_arc_geometry(state, v, omega, 0.5, geometry(state[:, :2], slot), slot, lo, hi, 1e-12)
    dense = arc_contact_time(state, v, omega, 0.5, centers, rho, LO, HI) / 0.5
    np.testing.assert_allclose(alpha, dense, rtol=1e-12, atol=1e-15)
    assert 0 < np.count_nonzero(alpha < 1.0) < n


def test_the_scalar_twin_equals_the_arc_sweep() -> None:
    from rantzer_envs.world.contact import arc_contact_time_xy

    rng = np.random.default_rng(17)
    for _ in range(400):
        centers = rng.uniform(-1.6, 1.6, (5, 2))
        rho = rng.uniform(0.05, 0.5, 5)
        start = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-np.pi, np.pi)])
        keep = np.linalg.norm(centers - start[:2], axis=1) > rho
        centers, rho = centers[keep], rho[keep]
        v = float(rng.uniform(-2, 2))
        omega = float(rng.choice([0.0, rng.uniform(-1, 1), rng.uniform(-20, 20)]))
        t = arc_contact_time(start[None], np.array([v]), np.array([omega]), 0.5, centers, rho, LO, HI)[0]
        discs = [(float(a), float(b), float(r)) for (a, b), r in zip(centers, rho)]
        got = arc_contact_time_xy(*start.tolist(), v, omega, 0.5, discs, tuple(LO), tuple(HI))
        assert got == pytest.approx(t, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_the_few_wall_pairs_on_floats_equal_the_numpy_solve(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The arc sweep's walls: a few (row, wall) pairs solved on Python floats give the numpy solve's fractions
    bit for bit (rows near the walls and corners, a start on or past a wall, straight and turning rows)."""
    import rantzer_envs.world.contact as contact

    rng = np.random.default_rng(seed)
    hits = 0
    for rows in (1, 3, 12, 40):
        state = np.column_stack([rng.uniform(-1.52, 1.52, (rows, 2)), rng.uniform(-np.pi, np.pi, rows)])
        state[: rows // 2, :2] = np.sign(state[: rows // 2, :2]) * rng.choice([1.45, 1.5, 1.5000001], (rows // 2, 2))
        v = rng.uniform(-3.0, 3.0, rows)
        omega = np.where(rng.random(rows) < 0.3, 0.0, rng.uniform(-2.5, 2.5, rows))
        slot = contact.Discs(*(np.full((1, rows), x) for x in (50.0, 50.0, 0.0, 0.0)))
        lo, hi = np.broadcast_to(LO, (rows, 2)), np.broadcast_to(HI, (rows, 2))
        trig = (np.cos(state[:, 2]), np.sin(state[:, 2]))
        geo = contact.geometry(state[:, :2], slot)
        out = {}
        for few in (0, 10**6):
            monkeypatch.setattr(contact, "_FEW_WALL_PAIRS", few)
            for cs in (None, trig):
                out[few, cs is None] = contact.sweep_arc_geometry(state, v, omega, 0.5, geo, slot, lo, hi, 1e-12, cs)
        for key in (True, False):
            assert out[0, key].tobytes() == out[10**6, key].tobytes()
        hits += np.count_nonzero(out[0, True] < 1.0)
    assert hits > 0


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_the_few_disc_pairs_and_hit_rows_on_floats_equal_the_numpy_solve(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The arc sweep's discs: a few (row, disc) pairs solved on Python floats, and a few colliding rows' arc
    times, give the numpy solve's fractions bit for bit (discs within the arc's reach, one touching its robot,
    straight and turning rows, forward and backward)."""
    import rantzer_envs.world.contact as contact

    rng = np.random.default_rng(seed)
    hits = 0
    for rows in (1, 3, 12, 40):
        state = np.column_stack([rng.uniform(-1.0, 1.0, (rows, 2)), rng.uniform(-np.pi, np.pi, rows)])
        v = rng.uniform(-3.0, 3.0, rows)
        omega = np.where(rng.random(rows) < 0.3, 0.0, rng.uniform(-2.5, 2.5, rows))
        radius = rng.uniform(0.05, 0.3, (3, rows))
        angle = rng.uniform(-np.pi, np.pi, (3, rows))
        dist = radius + rng.uniform(0.0, 0.8, (3, rows))
        dist[0, 0] = radius[0, 0]  # a disc touching its robot (c = 0 up to rounding)
        cx = state[:, 0] + dist * np.cos(angle)
        cy = state[:, 1] + dist * np.sin(angle)
        slot = contact.Discs(cx, cy, radius, radius * radius)
        lo, hi = np.broadcast_to(LO, (rows, 2)), np.broadcast_to(HI, (rows, 2))
        trig = (np.cos(state[:, 2]), np.sin(state[:, 2]))
        geo = contact.geometry(state[:, :2], slot)
        out = {}
        for few in (0, 10**6):
            monkeypatch.setattr(contact, "_FEW_DISC_PAIRS", few)
            monkeypatch.setattr(contact, "_FEW_HIT_ROWS", few)
            for cs in (None, trig):
                out[few, cs is None] = contact.sweep_arc_geometry(state, v, omega, 0.5, geo, slot, lo, hi, 1e-12, cs)
        for key in (True, False):
            assert out[0, key].tobytes() == out[10**6, key].tobytes()
        hits += np.count_nonzero(out[0, True] < 1.0)
    assert hits > 0
