"""GoalFramePolicy: rotation equivariance, exact log-probabilities, save/load, and its input checks."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from goal_frame_models import tiny_model
from stable_baselines3 import PPO

from rantzer_envs.sb3.goal_frame import (
    GoalFrameFeatures,
    GoalFrameGaussian,
    GoalFramePolicy,
    goal_frame,
    table_layout,
    to_goal,
    to_world,
)
from rantzer_envs.sb3.hyperparams import load_hyperparams, resolve_policy


def _rotate(obs: np.ndarray, angle: float) -> np.ndarray:
    """Rotate the goal offset and every obstacle offset of table observations by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    out = obs.copy()
    pairs = [(0, 1)] + [(2 + 4 * k, 3 + 4 * k) for k in range((obs.shape[1] - 2) // 4)]
    for a, b in pairs:
        x, y = obs[:, a].astype(np.float64), obs[:, b].astype(np.float64)
        out[:, a] = c * x - s * y
        out[:, b] = s * x + c * y
    return out


def _model(seed: int = 0, mirror: bool = False) -> tuple[PPO, np.ndarray]:
    return tiny_model("RantzerNav-v0", seed, 6, 7, log_std_init=-0.3, mirror=mirror)


def test_frames_are_inverse_rotations() -> None:
    rng = np.random.default_rng(0)
    obs = th.as_tensor(rng.normal(size=(20, 34)), dtype=th.float32)
    d, u = goal_frame(obs)
    np.testing.assert_allclose(d.numpy(), th.hypot(obs[:, 0], obs[:, 1]).numpy(), rtol=1e-6)
    g = to_goal(u, obs[:, 0:2])  # the goal itself lies on the first axis
    np.testing.assert_allclose(g[:, 0].numpy(), d.numpy(), rtol=1e-5)
    np.testing.assert_allclose(g[:, 1].numpy(), 0.0, atol=1e-5)
    a = th.as_tensor(rng.normal(size=(20, 2)), dtype=th.float32)
    np.testing.assert_allclose(to_world(u, to_goal(u, a)).numpy(), a.numpy(), atol=1e-5)
    at_goal = th.zeros((1, 34))
    assert goal_frame(at_goal)[1].tolist() == [[1.0, 0.0]]


def _reflect(obs: np.ndarray) -> np.ndarray:
    """Reflect table observations about the x axis (every offset's y negated)."""
    out = obs.copy()
    out[:, 1] = -obs[:, 1]
    out[:, 3::4] = -obs[:, 3::4]
    return out


@pytest.mark.parametrize("mirror", [False, True])
@pytest.mark.parametrize("angle", [0.3, 2.0, -2.9])
def test_actions_rotate_with_the_observation(angle: float, mirror: bool) -> None:
    model, obs = _model(mirror=mirror)
    a0, _ = model.predict(obs, deterministic=True)
    a1, _ = model.predict(_rotate(obs, angle), deterministic=True)
    c, s = math.cos(angle), math.sin(angle)
    expected = np.stack([c * a0[:, 0] - s * a0[:, 1], s * a0[:, 0] + c * a0[:, 1]], axis=1)
    # predict() clips to the action Box; compare where neither action was clipped
    inside = (np.abs(expected) < 1).all(axis=1) & (np.abs(a1) < 1).all(axis=1)
    assert inside.sum() >= 3
    np.testing.assert_allclose(a1[inside], expected[inside], atol=1e-5)
    feats = GoalFrameFeatures(model.observation_space, mirror=mirror)
    f0 = feats(th.as_tensor(obs))
    f1 = feats(th.as_tensor(_rotate(obs, angle)))
    np.testing.assert_allclose(f1.numpy(), f0.numpy(), atol=1e-5)


def _synthetic(n: int, seed: int = 0) -> np.ndarray:
    """Table observations with 1-4 sensed obstacles each (nearest first), goal offsets in the arena."""
    rng = np.random.default_rng(seed)
    obs = np.zeros((n, 34), dtype=np.float32)
    for i in range(n):
        obs[i, 0:2] = rng.uniform(-6, 6, 2)
        rows = []
        for _ in range(rng.integers(1, 5)):
            radius = rng.uniform(0.3, 0.8)
            angle = rng.uniform(0, 2 * np.pi)
            dist = radius + rng.uniform(0.05, 0.6)
            rows.append((dist, dist * np.cos(angle), dist * np.sin(angle), radius))
        for k, (_, dx, dy, radius) in enumerate(sorted(rows)):
            obs[i, 2 + 4 * k : 6 + 4 * k] = (dx, dy, radius, 1.0)
    return obs


def test_mirrored_policy_reflects_with_the_observation() -> None:
    model, _ = _model(seed=3, mirror=True)
    obs = _synthetic(40)
    a0, _ = model.predict(obs, deterministic=True)
    a1, _ = model.predict(_reflect(obs), deterministic=True)
    np.testing.assert_allclose(a1, a0 * np.array([1.0, -1.0]), atol=1e-5)
    for angle in (0.4, -2.2):  # still rotation-equivariant
        r0, _ = model.predict(_rotate(obs, angle), deterministic=True)
        c, s = math.cos(angle), math.sin(angle)
        expected = np.stack([c * a0[:, 0] - s * a0[:, 1], s * a0[:, 0] + c * a0[:, 1]], axis=1)
        inside = (np.abs(expected) < 1).all(axis=1) & (np.abs(r0) < 1).all(axis=1)
        np.testing.assert_allclose(r0[inside], expected[inside], atol=1e-5)
    plain, _ = _model(seed=3, mirror=False)
    b0, _ = plain.predict(obs, deterministic=True)
    b1, _ = plain.predict(_reflect(obs), deterministic=True)
    assert np.abs(b1 - b0 * np.array([1.0, -1.0])).max() > 1e-3  # not built into the plain policy


def test_log_prob_is_the_goal_frame_gaussian_density() -> None:
    model, obs = _model(seed=1)
    o = th.as_tensor(obs)
    with th.no_grad():
        actions, values, log_prob = model.policy(o)
        values2, log_prob2, entropy = model.policy.evaluate_actions(o, actions)
        dist = model.policy.get_distribution(o)
        # the density of a world action is the diagonal Gaussian's density of its goal-frame coordinates
        mean = dist.distribution.mean
        std = dist.distribution.stddev
        _, u = goal_frame(o)
        z = (to_goal(u, actions) - mean) / std
        manual = (-0.5 * z**2 - th.log(std) - 0.5 * math.log(2 * math.pi)).sum(dim=1)
    np.testing.assert_allclose(log_prob.numpy(), log_prob2.numpy(), rtol=1e-6)
    np.testing.assert_allclose(values.numpy(), values2.numpy(), rtol=1e-6)
    np.testing.assert_allclose(log_prob.numpy(), manual.numpy(), rtol=1e-5, atol=1e-5)
    assert entropy is not None and th.isfinite(entropy).all()
    # the mode is the rotated mean
    np.testing.assert_allclose(dist.mode().numpy(), to_world(u, mean).numpy(), atol=1e-6)


@pytest.mark.parametrize("mirror", [False, True])
def test_trains_saves_and_reloads(tmp_path: Path, mirror: bool) -> None:
    model, obs = _model(seed=2, mirror=mirror)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(128)
    assert any((p.detach() != b).any() for p, b in zip(model.policy.parameters(), before))
    model.save(tmp_path / "gf.zip")
    loaded = PPO.load(tmp_path / "gf.zip", device="cpu")
    assert isinstance(loaded.policy, GoalFramePolicy) and loaded.policy.mirror is mirror
    model.policy.save(tmp_path / "policy.pt")  # the policy alone, through its constructor parameters
    alone = GoalFramePolicy.load(tmp_path / "policy.pt", device="cpu")
    np.testing.assert_array_equal(alone.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_rejects_what_it_cannot_serve() -> None:
    with pytest.raises(ValueError, match=r"table observation"):
        PPO(GoalFramePolicy, gym.make("RantzerNav-v0", observation_mode="lidar", num_rays=31), device="cpu")
    # v1's 46 floats are 2 + 4 x 11 as well: decoded as 8 obstacle rows and the wall rows (the bounds), not as
    # 11 obstacles (tests/sb3/test_goal_frame_v1.py); a v0 table of 11 rows is never read as v1
    v0_11 = table_layout(gym.make("RantzerNav-v0", max_obstacles=11).observation_space)
    assert (v0_11.max_obstacles, v0_11.walls) == (11, False)
    v1_8 = table_layout(gym.make("RantzerNav-v1").observation_space)
    assert (v1_8.max_obstacles, v1_8.walls) == (8, True)
    with pytest.raises(ValueError, match=r"Box of shape \(2,\)"):
        PPO(GoalFramePolicy, gym.make("MountainCarContinuous-v0"), device="cpu")
    with pytest.raises(ValueError, match="use_sde=True is not supported"):
        PPO(GoalFramePolicy, gym.make("RantzerNav-v0"), use_sde=True, device="cpu")


def test_hyperparams_name_the_policy(tmp_path: Path) -> None:
    assert resolve_policy("GoalFramePolicy") is GoalFramePolicy
    assert resolve_policy("MlpPolicy") == "MlpPolicy"
    f = tmp_path / "h.yml"
    f.write_text("RantzerNav-v0:\n  policy: GoalFramePolicy\n  policy_kwargs: {mirror: true}\n")
    hp = load_hyperparams(f, "RantzerNav-v0", "ppo")
    assert hp.policy == "GoalFramePolicy" and hp.policy_kwargs == {"mirror": True}
    # the invalid blocks are in tests/sb3/test_hyperparams.py::test_bad_blocks_name_the_key


def test_distribution_from_params_needs_and_uses_the_axis() -> None:
    rng = np.random.default_rng(5)
    mean = th.as_tensor(rng.normal(size=(8, 2)), dtype=th.float32)
    log_std = th.full((2,), -0.7)
    angle = th.as_tensor(rng.uniform(0, 2 * np.pi, 8), dtype=th.float32)
    u = th.stack((th.cos(angle), th.sin(angle)), dim=1)
    dist = GoalFrameGaussian(2)
    np.testing.assert_allclose(
        dist.actions_from_params(mean, log_std, deterministic=True, axis=u).numpy(), to_world(u, mean).numpy()
    )
    actions, log_prob = dist.log_prob_from_params(mean, log_std, axis=u)
    z = (to_goal(u, actions) - mean) / th.exp(log_std)
    manual = (-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi)).sum(dim=1)
    np.testing.assert_allclose(log_prob.numpy(), manual.numpy(), rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="axis: GoalFrameGaussian needs the goal axis"):
        dist.actions_from_params(mean, log_std)
