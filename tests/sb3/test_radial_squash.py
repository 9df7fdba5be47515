"""GoalFramePolicy's squashed Gaussian (``squash=True``) and capped goal distance (``goal_range``)."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from goal_frame_models import tiny_model
from stable_baselines3 import PPO

from rantzer_envs.sb3.goal_frame import GoalFrameFeatures, GoalFramePolicy, RadialTanhGaussian, goal_frame, to_goal
from rantzer_envs.sb3.hyperparams import load_hyperparams


def _model(seed: int = 0, **kw: object) -> tuple[PPO, np.ndarray]:
    return tiny_model("RantzerNav-v1", seed, 8, 5, log_std_init=0.5, squash=True, **kw)


def test_squash_is_inverted_exactly() -> None:
    rng = np.random.default_rng(0)
    z = th.as_tensor(rng.normal(scale=1.5, size=(200, 2)), dtype=th.float64)
    a = RadialTanhGaussian.squash(z)
    assert (th.linalg.vector_norm(a, dim=1) < 1).all()
    # directions are kept, the norm is tanh of the norm
    np.testing.assert_allclose(th.linalg.vector_norm(a, dim=1).numpy(), np.tanh(np.hypot(*z.numpy().T)), rtol=1e-12)
    cross = a[:, 0] * z[:, 1] - a[:, 1] * z[:, 0]
    np.testing.assert_allclose(cross.numpy(), 0.0, atol=1e-12)
    back, _ = RadialTanhGaussian.unsquash(a)
    np.testing.assert_allclose(back.numpy(), z.numpy(), rtol=1e-8, atol=1e-8)
    tiny, log_det = RadialTanhGaussian.unsquash(th.zeros((1, 2), dtype=th.float64))
    assert tiny.abs().max() == 0 and abs(float(log_det[0])) < 1e-12  # slope 1 at the origin


def test_density_integrates_to_one_over_the_disk() -> None:
    """exp(log_prob) over the unit disk (polar midpoint rule) is 1: the change of variables is right."""
    n_r, n_t = 1500, 360
    r = (th.arange(n_r, dtype=th.float64) + 0.5) / n_r
    t = (th.arange(n_t, dtype=th.float64) + 0.5) / n_t * 2 * math.pi
    rr, tt = th.meshgrid(r, t, indexing="ij")
    pts = th.stack((rr * th.cos(tt), rr * th.sin(tt)), dim=-1).reshape(-1, 2)
    n = pts.shape[0]
    mean = th.tensor([[0.7, -0.4]], dtype=th.float64).expand(n, 2)
    axis = th.tensor([[0.6, 0.8]], dtype=th.float64).expand(n, 2)  # any goal direction: a rotation
    dist = RadialTanhGaussian(2)
    dist.proba_distribution(mean, th.tensor([-0.3, 0.2], dtype=th.float64)).with_axis(axis)
    density = th.exp(dist.log_prob(pts)).reshape(n_r, n_t)
    total = float((density * rr).sum() * (1.0 / n_r) * (2 * math.pi / n_t))
    assert abs(total - 1.0) < 2e-3


def test_squashed_policy_acts_inside_the_disk_and_rotates() -> None:
    model, obs = _model()
    for deterministic in (True, False):
        a, _ = model.predict(obs, deterministic=deterministic)
        assert (np.hypot(a[:, 0], a[:, 1]) < 1).all()  # never clipped by the env's box
    a0, _ = model.predict(obs, deterministic=True)
    angle = 2.3
    c, s = math.cos(angle), math.sin(angle)
    rot = obs.copy()
    pairs = [(0, 1)] + [(2 + 4 * k, 3 + 4 * k) for k in range(8)] + [(34 + 3 * w, 35 + 3 * w) for w in range(4)]
    for i, j in pairs:
        x, y = obs[:, i].astype(np.float64), obs[:, j].astype(np.float64)
        rot[:, i], rot[:, j] = c * x - s * y, s * x + c * y
    a1, _ = model.predict(rot, deterministic=True)
    expected = np.stack([c * a0[:, 0] - s * a0[:, 1], s * a0[:, 0] + c * a0[:, 1]], axis=1)
    np.testing.assert_allclose(a1, expected, atol=1e-5)  # everywhere: nothing is clipped


def test_rollout_and_update_log_probs_agree() -> None:
    model, obs = _model(seed=1)
    o = th.as_tensor(obs)
    with th.no_grad():
        actions, _, log_prob = model.policy(o)
        _, log_prob2, entropy = model.policy.evaluate_actions(o, actions)
        dist = model.policy.get_distribution(o)
        _, u = goal_frame(o)
        mean, std = dist.distribution.mean, dist.distribution.stddev
        z, log_det = RadialTanhGaussian.unsquash(to_goal(u, actions))
        gauss = (-0.5 * ((z - mean) / std) ** 2 - th.log(std) - 0.5 * math.log(2 * math.pi)).sum(dim=1)
    np.testing.assert_allclose(log_prob.numpy(), log_prob2.numpy(), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(log_prob.numpy(), (gauss - log_det).numpy(), rtol=1e-5, atol=1e-5)
    assert entropy is None  # no closed form: PPO estimates it from -log_prob
    model.learn(128)  # PPO trains with it


def test_goal_range_caps_the_goal_features(tmp_path: Path) -> None:
    space = gym.make("RantzerNav-v1").observation_space
    obs = np.zeros((3, 46), dtype=np.float32)
    obs[:, 0] = (20.0, 40.0, 3.0)
    capped = GoalFrameFeatures(space, goal_range=10.0)(th.as_tensor(obs))
    plain = GoalFrameFeatures(space)(th.as_tensor(obs))
    np.testing.assert_array_equal(capped[0].numpy(), capped[1].numpy())  # 20 and 40 look alike
    assert not np.array_equal(plain[0].numpy(), plain[1].numpy())
    np.testing.assert_array_equal(capped[2].numpy(), plain[2].numpy())  # nearer than the cap: unchanged
    model, o = _model(goal_range=10.0)
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    assert loaded.policy.goal_range == 10.0 and loaded.policy.squash is True
    np.testing.assert_array_equal(loaded.predict(o, deterministic=True)[0], model.predict(o, deterministic=True)[0])


@pytest.mark.parametrize("bad", [0.0, 4.9, float("inf"), float("nan"), True, "10"])
def test_bad_goal_range_names_the_field(bad: object) -> None:
    with pytest.raises(ValueError, match="goal_range="):
        PPO(GoalFramePolicy, gym.make("RantzerNav-v1"), device="cpu", policy_kwargs={"goal_range": bad})


def test_bad_squash_names_the_field() -> None:
    with pytest.raises(ValueError, match="squash="):
        PPO(GoalFramePolicy, gym.make("RantzerNav-v1"), device="cpu", policy_kwargs={"squash": 1})


def test_hyperparams_accept_the_options_for_goal_frame_only(tmp_path: Path) -> None:
    f = tmp_path / "h.yml"
    f.write_text("RantzerNav-v1:\n  policy: GoalFramePolicy\n  policy_kwargs: {squash: true, goal_range: 10}\n")
    assert load_hyperparams(f, "RantzerNav-v1", "ppo").policy_kwargs == {"squash": True, "goal_range": 10}
    f.write_text("RantzerNav-v1:\n  policy: MlpPolicy\n  policy_kwargs: {squash: true}\n")
    with pytest.raises(ValueError, match=r"policy_kwargs\.squash: is an option of GoalFramePolicy only"):
        load_hyperparams(f, "RantzerNav-v1", "ppo")


@pytest.mark.parametrize("squash", [False, True])
def test_log_std_min_floors_the_noise_but_not_the_mode(squash: bool, tmp_path: Path) -> None:
    floored, o = tiny_model("RantzerNav-v1", 0, 8, 5, log_std_init=-4.0, squash=squash, log_std_min=-1.0)
    plain, _ = tiny_model("RantzerNav-v1", 0, 8, 5, log_std_init=-4.0, squash=squash)
    obs = th.as_tensor(o)
    d_floor, d_plain = floored.policy.get_distribution(obs), plain.policy.get_distribution(obs)
    np.testing.assert_allclose(d_floor.distribution.stddev.detach().numpy(), math.exp(-1.0), rtol=1e-6)
    np.testing.assert_allclose(d_plain.distribution.stddev.detach().numpy(), math.exp(-4.0), rtol=1e-6)
    # same weights (same seed): the floor changes the noise only, not the deterministic action
    np.testing.assert_allclose(
        floored.predict(o, deterministic=True)[0], plain.predict(o, deterministic=True)[0], rtol=1e-6, atol=1e-7
    )
    floored.save(tmp_path / "m.zip")
    assert PPO.load(tmp_path / "m.zip", device="cpu").policy.log_std_min == -1.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "-1"])
def test_bad_log_std_min_names_the_field(bad: object) -> None:
    with pytest.raises(ValueError, match="log_std_min="):
        PPO(GoalFramePolicy, gym.make("RantzerNav-v1"), device="cpu", policy_kwargs={"log_std_min": bad})
