"""GoalFramePolicy on RantzerNav-v1 tables: the layout read off the space, wall-row features, equivariance."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.sb3.goal_frame import GOAL_FEATURES, ROW_FEATURES, GoalFrameFeatures, GoalFramePolicy, table_layout

K = 8
WALLS = 2 + 4 * K  # first float of the wall rows


def _pairs(n: int) -> list[tuple[int, int]]:
    """Index pairs (x, y) of every offset of a v1 table observation of ``n`` floats."""
    return (
        [(0, 1)] + [(2 + 4 * k, 3 + 4 * k) for k in range(K)] + [(WALLS + 3 * w, WALLS + 3 * w + 1) for w in range(4)]
    )


def _rotate(obs: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    out = obs.copy()
    for a, b in _pairs(obs.shape[1]):
        x, y = obs[:, a].astype(np.float64), obs[:, b].astype(np.float64)
        out[:, a], out[:, b] = c * x - s * y, s * x + c * y
    return out


def _reflect(obs: np.ndarray) -> np.ndarray:
    out = obs.copy()
    for _, b in _pairs(obs.shape[1]):
        out[:, b] = -obs[:, b]
    return out


def _synthetic(n: int, seed: int = 0) -> np.ndarray:
    """v1 table observations: 0-4 sensed obstacles (nearest first), 0-2 sensed walls (some nearer than them)."""
    rng = np.random.default_rng(seed)
    obs = np.zeros((n, WALLS + 12), dtype=np.float32)
    for i in range(n):
        obs[i, 0:2] = rng.uniform(-6, 6, 2)
        rows = []
        for _ in range(rng.integers(0, 5)):
            radius, angle = rng.uniform(0.3, 0.8), rng.uniform(0, 2 * np.pi)
            dist = radius + rng.uniform(0.05, 0.6)
            rows.append((dist - radius, dist * np.cos(angle), dist * np.sin(angle), radius))
        for k, (_, dx, dy, radius) in enumerate(sorted(rows)):
            obs[i, 2 + 4 * k : 6 + 4 * k] = (dx, dy, radius, 1.0)
        for w in rng.choice(4, size=rng.integers(0, 3), replace=False):
            gap = rng.uniform(0.05, 1.0)
            offset = {0: (-gap, 0.0), 1: (gap, 0.0), 2: (0.0, -gap), 3: (0.0, gap)}[int(w)]
            obs[i, WALLS + 3 * w : WALLS + 3 * w + 3] = (*offset, 1.0)
    return obs


def _model(mirror: bool, seed: int = 0) -> PPO:
    kw = {"net_arch": [32, 32], "log_std_init": -0.3, "mirror": mirror}
    env = gym.make("RantzerNav-v1")
    return PPO(GoalFramePolicy, env, n_steps=64, batch_size=64, n_epochs=1, device="cpu", seed=seed, policy_kwargs=kw)


def test_layout_is_read_off_the_v1_space() -> None:
    space = gym.make("RantzerNav-v1").observation_space
    assert table_layout(space) == NavObservationLayout("table", max_obstacles=K, walls=True)
    assert table_layout(gym.make("RantzerNav-v1", max_obstacles=3).observation_space).max_obstacles == 3
    features = GoalFrameFeatures(space)
    assert features.features_dim == GOAL_FEATURES + ROW_FEATURES * K + 6 * 4
    # an explicit layout is checked against the space
    assert table_layout(space, {"mode": "table", "max_obstacles": K, "walls": True}).walls
    with pytest.raises(ValueError, match="does not describe the observation space of shape"):
        table_layout(space, {"mode": "table", "max_obstacles": 11})


def test_refuses_lidar_with_a_clear_error() -> None:
    lidar = gym.make("RantzerNav-v1", observation_mode="lidar", num_rays=44)  # 46 floats, as the v1 table
    with pytest.raises(ValueError, match="table observation"):
        PPO(GoalFramePolicy, lidar, device="cpu")
    with pytest.raises(ValueError, match="needs observation_mode='table'"):
        table_layout(lidar.observation_space, NavObservationLayout("lidar", num_rays=44))


def test_wall_features_are_masked_and_used() -> None:
    features = GoalFrameFeatures(gym.make("RantzerNav-v1").observation_space)
    obs = _synthetic(30, seed=1)
    wall_part = features(th.as_tensor(obs))[:, GOAL_FEATURES + ROW_FEATURES * K :].reshape(30, 4, 6).numpy()
    valid = obs[:, WALLS + 2 :: 3] > 0.5
    assert valid.any() and (~valid).any()
    assert np.all(wall_part[~valid] == 0.0)
    np.testing.assert_allclose(
        wall_part[valid][:, 3], np.hypot(obs[:, WALLS::3], obs[:, WALLS + 1 :: 3])[valid], rtol=1e-5
    )
    # a policy's action depends on a sensed wall
    model = _model(mirror=False, seed=4)
    moved = obs.copy()
    moved[:, WALLS : WALLS + 3] = (-0.2, 0.0, 1.0)
    moved[:, WALLS + 3 : WALLS + 6] = (0.0, 0.0, 0.0)
    a0, _ = model.predict(obs, deterministic=True)
    a1, _ = model.predict(moved, deterministic=True)
    assert np.abs(a1 - a0).max() > 1e-4


@pytest.mark.parametrize("mirror", [False, True])
@pytest.mark.parametrize("angle", [0.3, -2.4])
def test_rotation_equivariant_with_walls(angle: float, mirror: bool) -> None:
    model = _model(mirror=mirror, seed=2)
    obs = _synthetic(40)
    a0, _ = model.predict(obs, deterministic=True)
    a1, _ = model.predict(_rotate(obs, angle), deterministic=True)
    c, s = math.cos(angle), math.sin(angle)
    expected = np.stack([c * a0[:, 0] - s * a0[:, 1], s * a0[:, 0] + c * a0[:, 1]], axis=1)
    inside = (np.abs(expected) < 1).all(axis=1) & (np.abs(a1) < 1).all(axis=1)
    assert inside.sum() >= 10
    np.testing.assert_allclose(a1[inside], expected[inside], atol=1e-5)


def test_mirrored_policy_reflects_with_walls() -> None:
    model = _model(mirror=True, seed=3)
    obs = _synthetic(40, seed=2)
    a0, _ = model.predict(obs, deterministic=True)
    a1, _ = model.predict(_reflect(obs), deterministic=True)
    np.testing.assert_allclose(a1, a0 * np.array([1.0, -1.0]), atol=1e-5)


def test_zip_alone_restores_the_v1_layout(tmp_path: Path) -> None:
    model = _model(mirror=True, seed=5)
    model.learn(64)
    model.save(tmp_path / "v1.zip")
    loaded = PPO.load(tmp_path / "v1.zip", device="cpu")
    assert isinstance(loaded.policy, GoalFramePolicy) and loaded.policy.layout.walls
    model.policy.save(tmp_path / "policy.pt")
    alone = GoalFramePolicy.load(tmp_path / "policy.pt", device="cpu")
    assert alone.layout == loaded.policy.layout
    obs = _synthetic(10, seed=3)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    np.testing.assert_array_equal(alone.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
