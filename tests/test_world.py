"""The pymunk World's swept queries vs exact circle geometry; the batched numpy sweep vs the World."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rantzer_envs.envs.nav.legacy_v0.kernels import sweep_fraction
from rantzer_envs.envs.nav.vector_rows import Obstacles
from rantzer_envs.world.pymunk_world import CONTACT_SKIN, HASH_LIMIT, World

ARENA = ((-5.0, -5.0), (5.0, 5.0))
mpmath.mp.dps = 40


def exact_fraction(
    start: np.ndarray, delta: np.ndarray, centers: np.ndarray, radii: np.ndarray, rho: float, arena=ARENA
) -> float:
    """First contact of the swept disc with circles and walls, in 40-digit arithmetic (1.0 if free)."""
    sx, sy = (mpmath.mpf(float(v)) for v in start)
    dx, dy = (mpmath.mpf(float(v)) for v in delta)
    best = mpmath.mpf(1)
    a = dx * dx + dy * dy
    for (cx, cy), r in zip(centers.tolist(), radii.tolist()):
        mx, my = sx - cx, sy - cy
        big = mpmath.mpf(r) + rho
        b = mx * dx + my * dy
        c = mx * mx + my * my - big * big
        disc = b * b - a * c
        if a > 0 and b < 0 and disc >= 0:
            t = (-b - mpmath.sqrt(disc)) / a
            best = min(best, t)
    if arena is not None:
        (x0, y0), (x1, y1) = arena
        for pos, d, lo, hi in ((sx, dx, x0, x1), (sy, dy, y0, y1)):
            if d > 0:
                best = min(best, (hi - rho - pos) / d)
            if d < 0:
                best = min(best, (lo + rho - pos) / d)
    return float(best)


def random_layout(rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray]:
    centers: list[np.ndarray] = []
    radii: list[float] = []
    while len(centers) < m:
        r = float(rng.uniform(0.2, 1.0))
        c = rng.uniform(-4.0 + r, 4.0 - r, 2)
        if all(np.linalg.norm(c - c2) > r + r2 + 0.05 for c2, r2 in zip(centers, radii)):
            centers.append(c)
            radii.append(r)
    return np.array(centers), np.array(radii)


def batched(world: World) -> Obstacles:
    """The World's geometry as a one-env slot-major table for :func:`sweep_fraction`."""
    (x0, y0), (x1, y1) = world.arena if world.arena is not None else ((-1e9, -1e9), (1e9, 1e9))
    return Obstacles(
        cx=world.centers[:, 0:1].copy(),
        cy=world.centers[:, 1:2].copy(),
        radius=(world.radii + world.robot_radius)[:, None],
        r2=((world.radii + world.robot_radius) ** 2)[:, None],
        mask=np.ones((len(world.radii), 1), dtype=bool),
        lo=np.array([[x0, y0]]),
        hi=np.array([[x1, y1]]),
        rho=np.array([world.robot_radius]),
    )


def free_start(rng: np.random.Generator, centers: np.ndarray, radii: np.ndarray, rho: float) -> np.ndarray:
    while True:
        p = rng.uniform(-4.5 + rho, 4.5 - rho, 2)
        if np.all(np.linalg.norm(centers - p, axis=1) > radii + rho + 1e-3):
            return p


@pytest.mark.parametrize("rho", [0.0, 0.05, 0.3])
def test_sweep_matches_exact_geometry_on_random_layouts(rho: float) -> None:
    rng = np.random.default_rng(int(rho * 100))
    hits = 0
    for _layout in range(15):
        centers, radii = random_layout(rng, 6)
        world = World(centers, radii, rho, 1, ARENA)
        table = batched(world)
        for _motion in range(40):
            start = free_start(rng, centers, radii, rho)
            delta = rng.normal(size=2) * rng.choice([0.05, 1.0, 20.0])  # short, medium, tunnelling
            exact = exact_fraction(start, delta, centers, radii, rho)
            alpha = world.sweep_static(start, delta)
            numpy_alpha = float(sweep_fraction(start[None], delta[None], table)[0])
            assert alpha == pytest.approx(exact, abs=1e-9)
            assert numpy_alpha == pytest.approx(exact, abs=1e-12)
            assert world.sweep_static_xy(float(start[0]), float(start[1]), float(delta[0]), float(delta[1])) == alpha
            hits += exact < 1.0
    assert hits > 100  # the layouts exercise contacts, not only free motions


@pytest.mark.parametrize("rho", [0.0, 0.25])
@pytest.mark.parametrize("offset", [-1e-7, -1e-9, 1e-9, 1e-7])
def test_grazing_motion_hits_iff_it_passes_inside_the_contact_distance(rho: float, offset: float) -> None:
    centers = np.array([[0.0, 0.0], [3.0, 3.0]])
    radii = np.array([1.0, 0.5])
    world = World(centers, radii, rho, 1, ARENA)
    height = 1.0 + rho + offset
    start, delta = np.array([-3.0, height]), np.array([6.0, 0.0])
    alpha = world.sweep_static(start, delta)
    numpy_alpha = float(sweep_fraction(start[None], delta[None], batched(world))[0])
    assert (alpha < 1.0) == (offset < 0.0)
    assert (numpy_alpha < 1.0) == (offset < 0.0)


@pytest.mark.parametrize("rho", [0.1, 0.3])
def test_disc_sliding_along_a_wall_is_stopped(rho: float) -> None:
    """Regression: pymunk's radius query misses a wall the centre line does not reach."""
    world = World(np.array([[0.0, 0.0], [2.0, 2.0]]), np.array([0.5, 0.5]), rho, 1, ARENA)
    start = np.array([5.0 - rho - 0.05, -4.0])
    delta = np.array([0.1, 0.02])
    exact = exact_fraction(start, delta, world.centers, world.radii, rho)
    assert exact == pytest.approx(0.5)
    assert world.sweep_static(start, delta) == pytest.approx(exact, abs=1e-12)


def test_disc_passing_a_circle_outside_its_box_is_stopped() -> None:
    """Regression: the centre line misses the obstacle's bounding box but the disc touches the obstacle."""
    world = World(np.array([[0.0, 0.0], [3.0, -3.0], [-3.0, 3.0]]), np.array([1.0, 0.5, 0.5]), 0.6, 1, ARENA)
    start, delta = np.array([-3.0, 1.5]), np.array([6.0, 0.0])
    assert world.sweep_static(start, delta) == pytest.approx(
        exact_fraction(start, delta, world.centers, world.radii, 0.6), abs=1e-12
    )
    assert world.sweep_static(start, delta) < 1.0


@given(
    x=st.floats(-4.0, 4.0),
    y=st.floats(-4.0, 4.0),
    angle=st.floats(0.0, 2 * math.pi),
    length=st.floats(1e-9, 1e3),
    rho=st.sampled_from([0.0, 0.01, 0.4]),
)
def test_move_robot_never_ends_inside(x: float, y: float, angle: float, length: float, rho: float) -> None:
    centers = np.array([[0.0, 0.0], [2.2, 0.0], [-1.0, 2.5]])
    radii = np.array([1.0, 1.1, 0.8])
    start = np.array([x, y])
    if np.any(np.linalg.norm(centers - start, axis=1) <= radii + rho) or np.any(np.abs(start) >= 5.0 - rho):
        return
    world = World(centers, radii, rho, 1, ARENA)
    world.set_robot(0, start)
    new, collided = world.move_robot(0, length * np.array([math.cos(angle), math.sin(angle)]))
    assert np.all(np.linalg.norm(centers - new, axis=1) > radii + rho - 1e-12)
    assert np.all(np.abs(new) <= 5.0 - rho + 1e-12)
    np.testing.assert_array_equal(world.positions[0], new)
    if not collided:
        np.testing.assert_allclose(new - start, length * np.array([math.cos(angle), math.sin(angle)]), atol=1e-9)


def test_move_robot_stops_a_skin_before_contact() -> None:
    world = World(np.array([[0.0, 0.0]]), np.array([1.0]), 0.2, 1, ARENA)
    world.set_robot(0, [-3.0, 0.0])
    new, collided = world.move_robot(0, [5.0, 0.0])
    assert collided
    assert new[0] == pytest.approx(-1.2 - CONTACT_SKIN, abs=1e-12)
    assert world.static_clearance(new) == pytest.approx(CONTACT_SKIN, abs=1e-12)


def test_ray_cast_and_clearance_match_exact_distances() -> None:
    world = World(np.array([[0.0, 0.0]]), np.array([1.0]), 0.0, 1, ARENA)
    ranges = world.ray_cast([-3.0, 0.0], [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]], 10.0)
    np.testing.assert_allclose(ranges, [2.0, 2.0, 5.0], atol=1e-12)
    assert world.static_clearance([0.0, 3.0]) == pytest.approx(2.0)
    assert world.static_clearance([4.5, 4.0]) == pytest.approx(0.5)


@pytest.mark.parametrize("rho", [0.0, 0.15])
def test_a_world_whose_obstacles_are_replaced_answers_as_a_new_world(rho: float) -> None:
    """``set_obstacles`` (the single env's moving windows): every swept query as a world built anew, including
    after a swap through more than :data:`HASH_LIMIT` obstacles and back."""
    rng = np.random.default_rng(4)
    arena = ((-6.0, -6.0), (6.0, 6.0))
    kept = World(np.zeros((0, 2)), np.zeros(0), rho, 1, arena)
    for m in (3, 0, HASH_LIMIT + 20, 5):
        centers = rng.uniform(-5.0, 5.0, (m, 2))
        radii = rng.uniform(0.1, 0.4, m)
        kept.set_obstacles(centers, radii)
        fresh = World(centers, radii, rho, 1, arena)
        starts = rng.uniform(-6.0, 6.0, (300, 2))
        moves = rng.uniform(-2.0, 2.0, (300, 2))
        got = [kept.sweep_static_xy(x, y, dx, dy) for (x, y), (dx, dy) in zip(starts.tolist(), moves.tolist())]
        want = [fresh.sweep_static_xy(x, y, dx, dy) for (x, y), (dx, dy) in zip(starts.tolist(), moves.tolist())]
        assert got == want
        assert min(want) < 1.0  # some motions hit something
        np.testing.assert_array_equal(kept.centers, fresh.centers)
