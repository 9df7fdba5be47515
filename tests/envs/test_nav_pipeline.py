"""The step pipeline and the observation layout: one function for floats (single env) and arrays (batched)."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.envs.nav import pipeline
from rantzer_envs.envs.nav.config import RewardWeights
from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.world.scalar import SCALAR
from rantzer_envs.world.walls import wall_clearance


def test_saturate_back_off_and_clearance_agree_on_floats_and_arrays() -> None:
    rng = np.random.default_rng(0)
    a = np.concatenate([rng.uniform(-3, 3, (500, 2)), [[1e6, -1e6], [0.0, 0.0], [0.6, 0.8], [-1.0, 1.0]]])
    ax, ay = pipeline.saturate(a[:, 0], a[:, 1], np)
    for i in range(len(a)):
        x, y = pipeline.saturate(float(a[i, 0]), float(a[i, 1]), SCALAR)
        assert (x, y) == (ax[i], ay[i])  # bit for bit
        assert x * x + y * y <= 1.0 + 1e-15
    inside = np.hypot(*np.clip(a, -1, 1).T) <= 1.0
    np.testing.assert_array_equal(np.stack([ax, ay], 1)[inside], np.clip(a, -1, 1)[inside])  # untouched
    alpha = rng.uniform(0, 1, 50)
    dx, dy = rng.uniform(-1, 1, (2, 50))
    frac = pipeline.back_off(alpha, dx, dy, np)
    assert [pipeline.back_off(float(u), float(v), float(w), SCALAR) for u, v, w in zip(alpha, dx, dy)] == frac.tolist()
    assert np.all(frac >= 0.0) and np.all(frac < alpha)
    q = rng.uniform(-4, 4, (50, 2))
    clear = wall_clearance(q[:, 0], q[:, 1], -5.0, -5.0, 5.0, 5.0, 0.2, np)
    assert [wall_clearance(x, y, -5.0, -5.0, 5.0, 5.0, 0.2, SCALAR) for x, y in q.tolist()] == clear.tolist()


def test_outcome_and_reward_terms_on_bools_and_bool_arrays() -> None:
    w = RewardWeights()
    dist = np.array([0.05, 0.05, 1.0, 1.0])
    collided = np.array([False, True, False, True])
    success, terminated = pipeline.outcome(dist, 0.1, collided)
    np.testing.assert_array_equal(success, [True, False, False, False])
    np.testing.assert_array_equal(terminated, [True, True, False, True])
    terms = pipeline.reward_terms(w, 2.0, dist, success, collided)
    for i in range(4):
        s, t = pipeline.outcome(float(dist[i]), 0.1, bool(collided[i]))
        assert (s, t) == (success[i], terminated[i]) and type(s) is bool
        one = pipeline.reward_terms(w, 2.0, float(dist[i]), s, bool(collided[i]))
        for name in pipeline.REWARD_TERMS:
            assert one[name] == terms[name] if np.ndim(terms[name]) == 0 else one[name] == terms[name][i]
        assert pipeline.total_reward(one) == pytest.approx(float(pipeline.total_reward(terms)[i]), abs=0)
    assert np.array_equal(terms["goal"], [10.0, 0.0, 0.0, 0.0]) and not np.signbit(terms["collision"][0])


def test_layout_encode_decode_round_trip_and_bounds() -> None:
    layout = NavObservationLayout("table", 3, walls=True)
    assert layout.size == 2 + 12 + 12 and list(layout.slices) == ["goal", "obstacles", "walls"]
    rows = [(0.5, -0.25, 0.75), (1.0, 1.0, 0.5)]
    walls = [-1.0, 0.0, 0.0, 0.0, 0.0, -0.5, 0.0, 0.0]
    obs = layout.encode_xy(0.1, 0.2, rows, walls, [True, False, True, False])
    f = layout.decode(obs)
    np.testing.assert_array_equal(f["obstacle_valid"], [True, True, False])
    np.testing.assert_allclose(f["obstacle_offset"][:2], [[0.5, -0.25], [1.0, 1.0]])
    np.testing.assert_array_equal(f["wall_valid"], [True, False, True, False])
    batched = layout.encode(
        np.array([[0.1, 0.2]]),
        np.array([[[0.5, -0.25], [1.0, 1.0], [0.0, 0.0]]]),
        np.array([[0.75, 0.5, 0.0]]),
        np.array([[True, True, False]]),
        np.array(walls).reshape(1, 4, 2),
        np.array([[True, False, True, False]]),
    )
    np.testing.assert_array_equal(batched[0], obs)
    space = layout.observation_space(10.0, 1.5, 1.5, local=True)
    assert space.contains(obs) and space.shape == (layout.size,)


def test_the_layout_carries_its_mode() -> None:
    lidar = NavObservationLayout("lidar", num_rays=44)
    table = NavObservationLayout("table", 8, walls=True)
    assert lidar.size == table.size == 46
    table.require("table", "x")
    with pytest.raises(ValueError, match=r"policy X: needs observation_mode='table', but .* 'lidar' mode"):
        lidar.require("table", "policy X")
    with pytest.raises(ValueError, match="walls=True"):
        NavObservationLayout("lidar", num_rays=4, walls=True)
    with pytest.raises(ValueError, match="mode='radar'"):
        NavObservationLayout("radar")
