"""The vectorised contact and sensing code of formation_v0 against the pymunk World and brute force."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.core.formation import sensed_mask
from rantzer_envs.envs.formation.physics import (
    SensingOverflowError,
    all_pairs,
    candidate_pairs,
    contact_times,
    pair_matrices,
    random_positions,
    sensed_slots,
    sensed_slots_dense,
    swept_step,
)
from rantzer_envs.world.pymunk_world import World

R = 0.1


def _pymunk_fraction(world: World, q: np.ndarray, i: int, j: int, di: np.ndarray, dj: np.ndarray) -> float:
    world.set_positions(q)
    return world.sweep_robot_pair(i, j, di, dj)


def test_contact_times_match_pymunk_on_random_layouts_including_grazing() -> None:
    rng = np.random.default_rng(0)
    world = World(np.zeros((0, 2)), np.zeros(0), R, 2)
    hits = grazes = 0
    for k in range(600):
        p = rng.normal(size=2)
        p *= (2 * R + rng.uniform(1e-3, 0.5)) / np.linalg.norm(p)
        if k % 3 == 0:
            # grazing: the relative motion passes the contact circle tangentially, just inside or outside
            dist = float(np.linalg.norm(p))
            normal = p / dist
            tangent = np.array([-normal[1], normal[0]])
            closest = 2 * R + rng.choice([-1.0, 1.0]) * rng.uniform(1e-6, 1e-3)
            along = np.sqrt(dist**2 - closest**2)
            # the closest point p + t v is closest * tangent at t = 1 / 1.5
            v = 1.5 * (closest * tangent - p)
            assert np.linalg.norm(p + v / 1.5) == pytest.approx(closest) and along > 0
            grazes += 1
        else:
            v = rng.normal(size=2) * rng.uniform(0.01, 2.0)
        di = rng.uniform(0, 1) * v
        dj = di - v
        q = np.array([p, [0.0, 0.0]])
        t_np = float(contact_times(p[None], v[None], 2 * R)[0])
        world.set_positions(q)
        t_pm = world.sweep_robot_pair(0, 1, di, dj)
        gap = closest_gap(p, v)
        if gap > 0:
            assert np.isinf(t_np) and t_pm == 1.0
        else:
            hits += 1
            assert t_np == pytest.approx(t_pm, abs=1e-7)
    assert hits > 100
    assert grazes == 200


def closest_gap(p: np.ndarray, v: np.ndarray) -> float:
    """Closest centre distance minus 2R over t in [0, 1]."""
    t = np.clip(-np.dot(p, v) / max(np.dot(v, v), 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(p + t * v) - 2 * R)


def test_contact_times_definition() -> None:
    p = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.5]])
    v = np.array([[-2.0, 0.0], [-0.5, 0.0], [2.0, 0.0], [-5.0, 0.0]])
    t = contact_times(p, v, 0.2)
    assert t[0] == pytest.approx(0.4)  # |1 - 2t| = 0.2
    assert np.isinf(t[1])  # stops at 0.5 > 0.2
    assert np.isinf(t[2])  # moving apart
    assert np.isinf(t[3])  # passes at 0.5 > 0.2


@pytest.mark.parametrize("speed", [1e-3, 1.0, 1e3, 1e9])
def test_no_tunnelling_at_any_speed(speed: float) -> None:
    q = np.array([[-1.0, 0.0], [1.0, 0.001]])
    delta = np.array([[speed, 0.0], [-speed, 0.0]])
    new_q, fraction, hits = swept_step(q, delta, R, all_pairs(2))
    if speed < 0.9:
        assert fraction == 1.0 and len(hits) == 0
    else:
        assert len(hits) == 1 and tuple(hits[0]) == (0, 1)
        gap = np.linalg.norm(new_q[0] - new_q[1]) - 2 * R
        assert 0.0 < gap < 1e-6 * max(1.0, speed)
        assert new_q[0, 0] < new_q[1, 0]


def test_swept_step_never_overlaps_with_extreme_random_motion() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = random_positions(rng, 60, ((-3.0, -3.0), (3.0, 3.0)), 2 * R * 1.01, R)
        delta = rng.normal(size=q.shape) * rng.choice([0.01, 1.0, 100.0])
        pairs = all_pairs(60)
        new_q, fraction, hits = swept_step(q, delta, R, pairs)
        bound = float(np.max(np.linalg.norm(delta, axis=1)))
        assert swept_step(q, delta, R, pairs, max_step=bound)[1] == fraction
        d = np.linalg.norm(new_q[:, None] - new_q[None], axis=2) + np.eye(60)
        assert d.min() > 2 * R
        # every pair was collision free up to the fraction carried out
        assert (fraction < 1.0) == (len(hits) > 0)


def test_kd_tree_and_brute_force_broad_phase_agree() -> None:
    rng = np.random.default_rng(2)
    q = rng.uniform(-5, 5, size=(300, 2))
    tree = {tuple(p) for p in candidate_pairs(q, 0.7)}
    brute = {tuple(p) for p in candidate_pairs(q, 0.7, all_pairs(300))}
    assert tree == brute and len(tree) > 100


def test_sensed_slots_match_core_sensed_mask_nearest_first() -> None:
    rng = np.random.default_rng(3)
    q = random_positions(rng, 80, ((-2.0, -2.0), (2.0, 2.0)), 2 * R, R)
    s = 0.5
    rel, valid = sensed_slots(q, candidate_pairs(q, s), s, 24)
    mask = sensed_mask(q, s)
    for i in range(80):
        js = np.flatnonzero(mask[i])
        expect = q[js] - q[i]
        expect = expect[np.argsort(np.linalg.norm(expect, axis=1), kind="stable")]
        assert valid[i].sum() == len(js)
        np.testing.assert_allclose(rel[i, : len(js)], expect)
        assert np.all(rel[i, len(js) :] == 0.0)


def test_dense_and_pair_sensing_agree_including_ties() -> None:
    rng = np.random.default_rng(6)
    for trial in range(20):
        if trial % 2:
            q = random_positions(rng, 40, ((-1.5, -1.5), (1.5, 1.5)), 2 * R, R)
        else:  # a lattice: many equal distances
            q = 0.25 * np.stack(np.meshgrid(np.arange(6), np.arange(6)), axis=-1).reshape(-1, 2).astype(float)
        a = sensed_slots(q, all_pairs(len(q)), 0.55, 24)
        b = sensed_slots_dense(*pair_matrices(q), 0.55, 24)
        np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_allclose(a[0], b[0], atol=1e-15)


def test_sensing_overflow_names_max_sensed() -> None:
    q = np.array([[0.0, 0.0], [0.3, 0.0], [-0.3, 0.0], [0.0, 0.3]])
    with pytest.raises(SensingOverflowError, match="max_sensed=2"):
        sensed_slots(q, all_pairs(4), 0.5, 2)
    with pytest.raises(SensingOverflowError, match="max_sensed=2"):
        sensed_slots_dense(*pair_matrices(q), 0.5, 2)


def test_random_positions_respect_min_distance_and_arena() -> None:
    rng = np.random.default_rng(4)
    arena = ((-10.0, -5.0), (10.0, 5.0))
    q = random_positions(rng, 500, arena, 0.4, 0.1)
    assert np.all(q >= [-9.9, -4.9]) and np.all(q <= [9.9, 4.9])
    assert len(candidate_pairs(q, 0.4)) == 0
    with pytest.raises(ValueError, match="arena"):
        random_positions(rng, 500, ((0.0, 0.0), (1.0, 1.0)), 0.4, 0.1, max_rounds=5)


def test_first_contact_of_a_whole_step_matches_pymunk_world() -> None:
    rng = np.random.default_rng(5)
    n = 25
    world = World(np.zeros((0, 2)), np.zeros(0), R, n)
    contacts = 0
    for _ in range(40):
        q = random_positions(rng, n, ((-1.5, -1.5), (1.5, 1.5)), 2 * R * 1.001, R)
        delta = rng.normal(size=q.shape) * 0.3
        pairs = all_pairs(n)
        t = contact_times(q[pairs[:, 0]] - q[pairs[:, 1]], delta[pairs[:, 0]] - delta[pairs[:, 1]], 2 * R)
        world.set_positions(q)
        reference = min(world.sweep_robot_pair(int(i), int(j), delta[i], delta[j]) for i, j in pairs)
        first = float(np.min(t))
        if reference < 1.0:
            contacts += 1
            assert first == pytest.approx(reference, abs=1e-7)
            _, fraction, hits = swept_step(q, delta, R, pairs)
            assert fraction <= first and len(hits) >= 1
        else:
            assert np.isinf(first)
    assert contacts > 10
