"""OffsetFramePolicy (a unicycle's goal-frame velocity policy tracked at an offset point): exact
log-probabilities of its linear action map, reflection equivariance, the heading features, save/load and its
input checks."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

import rantzer_envs  # noqa: F401  (registers the envs)
from rantzer_envs.sb3.frame_dist import RadialTanhGaussian
from rantzer_envs.sb3.hyperparams import load_hyperparams, resolve_policy
from rantzer_envs.sb3.robot_frame import OffsetFrameFeatures, OffsetFramePolicy, OffsetPointGaussian
from tests.sb3.unicycle_models import reflect_table, unicycle_env, unicycle_observations

GAIN = 2.5


def _model(mirror: bool = True, seed: int = 0, mirror_by: str = "nearest") -> PPO:
    kwargs = {"net_arch": {"pi": [16], "vf": [16]}, "turn_gain": GAIN, "mirror": mirror, "log_std_init": -0.5}
    kwargs["mirror_by"] = mirror_by
    env = unicycle_env()
    return PPO(OffsetFramePolicy, env, policy_kwargs=kwargs, n_steps=32, batch_size=32, seed=seed, device="cpu")


def test_the_action_map_keeps_log_probabilities_exact() -> None:
    rng = np.random.default_rng(1)
    mean = th.as_tensor(rng.normal(size=(50, 2)), dtype=th.float32)
    log_std = th.tensor([-0.4, -0.9])
    axis = th.nn.functional.normalize(th.as_tensor(rng.normal(size=(50, 2)), dtype=th.float32), dim=1)
    sign = th.where(th.as_tensor(rng.uniform(size=50)) < 0.5, -1.0, 1.0)
    dist = OffsetPointGaussian(2, GAIN).proba_distribution(mean, log_std).with_axis(axis, sign)
    ref = RadialTanhGaussian(2).proba_distribution(mean, log_std).with_axis(axis, sign)
    a = dist.sample()
    u = th.stack((a[:, 0], a[:, 1] / GAIN), dim=1)
    assert float(th.linalg.vector_norm(u, dim=1).max()) < 1.0  # the velocity lies in the unit disk
    np.testing.assert_allclose(dist.log_prob(a).numpy(), (ref.log_prob(u) - math.log(GAIN)).numpy(), rtol=1e-6)
    mode = dist.mode()
    np.testing.assert_allclose(mode[:, 0].numpy(), ref.mode()[:, 0].numpy(), rtol=1e-6)
    np.testing.assert_allclose(mode[:, 1].numpy(), GAIN * ref.mode()[:, 1].numpy(), rtol=1e-6)
    # the density integrates to one: the map's Jacobian is accounted for (Monte Carlo over a box of actions)
    one = OffsetPointGaussian(2, GAIN).proba_distribution(th.tensor([[0.3, -0.2]]), th.tensor([-0.5, -0.5]))
    one.with_axis(th.tensor([[1.0, 0.0]]))
    grid = th.stack(th.meshgrid(th.linspace(-1, 1, 401), th.linspace(-GAIN, GAIN, 401), indexing="ij"), -1)
    pts = grid.reshape(-1, 2)
    dens = th.exp(one.log_prob(pts)) * (1 / (1.0 * GAIN))  # density w.r.t. u after the change of variables
    inside = th.linalg.vector_norm(th.stack((pts[:, 0], pts[:, 1] / GAIN), 1), dim=1) < 1.0
    cell = (2 / 400) * (2 * GAIN / 400)
    assert abs(float((th.exp(one.log_prob(pts)) * inside).sum()) * cell - 1.0) < 0.02
    assert float(dens.max()) > 0.0


def test_evaluate_actions_agrees_with_the_sampled_log_probabilities() -> None:
    model = _model()
    obs = th.as_tensor(unicycle_observations())
    actions, _, log_prob = model.policy(obs)
    _, again, entropy = model.policy.evaluate_actions(obs, actions)
    np.testing.assert_allclose(again.detach().numpy(), log_prob.detach().numpy(), rtol=1e-5, atol=1e-5)
    assert entropy is None  # PPO then uses the sample estimate -log_prob


def test_a_mirrored_policy_reflects_its_turn_with_the_scene() -> None:
    """Where something is sensed (the mirror's side is then defined), reflecting the scene about the heading
    reflects the turn and keeps the speed."""
    model = _model(mirror=True, seed=4)
    obs = unicycle_observations(400)
    k = (obs.shape[1] - 2 - 12) // 4
    sensed = (obs[:, 5] > 0.5) | (obs[:, 2 + 4 * k + 2 :: 3] > 0.5).any(axis=1)
    obs = obs[sensed]
    assert len(obs) >= 20
    _check_reflection(model, obs)


def test_mirrored_by_the_goal_side_it_reflects_its_turn_everywhere() -> None:
    """``mirror_by="goal"``: the side is the goal's, defined wherever the goal is not dead ahead or behind."""
    model = _model(mirror=True, seed=5, mirror_by="goal")
    obs = unicycle_observations(100)
    assert np.all(np.abs(obs[:, 1]) > 1e-6)
    _check_reflection(model, obs)
    features = model.policy.features_extractor
    heading_lateral = features(th.as_tensor(obs))[:, -1].detach().numpy()
    assert np.all(heading_lateral <= 0.0)  # the goal lies left of the heading in the mirrored frame


def _check_reflection(model: PPO, obs: np.ndarray) -> None:
    a, _ = model.predict(obs, deterministic=True)
    b, _ = model.predict(reflect_table(obs), deterministic=True)
    np.testing.assert_allclose(b[:, 0], a[:, 0], atol=1e-5)
    np.testing.assert_allclose(b[:, 1], -a[:, 1], atol=1e-5)


def test_the_heading_features_are_the_heading_in_the_goal_frame() -> None:
    env = unicycle_env()
    features = OffsetFrameFeatures(env.observation_space, mirror=False)
    obs = np.zeros((3, env.observation_space.shape[0]), dtype=np.float32)
    obs[:, 0:2] = [[2.0, 0.0], [-3.0, 0.0], [0.0, 1.5]]  # goal ahead, behind, to the left
    out = features(th.as_tensor(obs))[:, -2:].numpy()
    np.testing.assert_allclose(out, [[1.0, 0.0], [-1.0, 0.0], [0.0, -1.0]], atol=1e-6)
    assert features.features_dim == out.shape[1] + features(th.as_tensor(obs)).shape[1] - 2


@pytest.mark.parametrize("mirror", [False, True])
def test_without_the_heading_the_features_are_the_holonomic_policys(mirror: bool) -> None:
    """``heading=False``: GoalFrameFeatures' features, so the goal-frame velocity does not see the heading."""
    from rantzer_envs.sb3.goal_frame import GoalFrameFeatures

    env = unicycle_env()
    without = OffsetFrameFeatures(env.observation_space, mirror=mirror, heading=False)
    holonomic = GoalFrameFeatures(env.observation_space, mirror=mirror)
    with_heading = OffsetFrameFeatures(env.observation_space, mirror=mirror)
    obs = th.as_tensor(unicycle_observations(8))
    assert without.features_dim == holonomic.features_dim == with_heading.features_dim - 2
    th.testing.assert_close(without(obs), holonomic(obs))
    th.testing.assert_close(without(obs), with_heading(obs)[:, :-2])


def test_a_row_set_does_not_depend_on_the_order_of_the_rows() -> None:
    """``row_set=W``: the pooled obstacle features are the same for any order of the sensed rows (the flat ones
    are not), and W of them replace the 7 K flat ones."""
    env = unicycle_env()
    th.manual_seed(0)
    pooled = OffsetFrameFeatures(env.observation_space, mirror=True, mirror_by="goal", row_set=16)
    flat = OffsetFrameFeatures(env.observation_space, mirror=True, mirror_by="goal")
    k = pooled.max_obstacles
    assert pooled.features_dim == flat.features_dim - 7 * k + 16
    rng = np.random.default_rng(4)
    obs = np.zeros((6, env.observation_space.shape[0]), dtype=np.float32)
    obs[:, 0:2] = rng.uniform(-4, 4, (6, 2))
    rows = obs[:, 2 : 2 + 4 * k].reshape(6, k, 4)  # (x, y, inflated radius, valid) per row
    rows[:, :3, 0:2] = rng.uniform(-2, 2, (6, 3, 2))
    rows[:, :3, 2] = rng.uniform(0.3, 0.8, (6, 3))
    rows[:, :3, 3] = 1.0
    obs = th.as_tensor(obs)
    swapped = obs.clone()
    swapped[:, 2 : 2 + 4 * k] = th.as_tensor(rows[:, [1, 2, 0, *range(3, k)]].reshape(6, -1))
    th.testing.assert_close(pooled(swapped), pooled(obs))
    assert (flat(swapped) - flat(obs)).abs().max() > 1e-2
    dropped = obs.clone()
    dropped[:, 2 + 4 * 2 : 2 + 4 * 3] = 0.0  # the third row unsensed: the pooled features see it
    assert (pooled(dropped) - pooled(obs)).abs().max() > 1e-4
    none = th.zeros_like(obs[:1])
    none[:, 0:2] = th.tensor([3.0, 1.0])
    features = pooled(none)
    assert th.isfinite(features).all()


def test_save_and_load_keep_the_turn_gain(tmp_path: Path) -> None:
    model = _model(seed=2)
    model.learn(64)
    obs = unicycle_observations(6)
    before, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    assert isinstance(loaded.policy, OffsetFramePolicy) and loaded.policy.turn_gain == GAIN
    assert loaded.policy.heading is True
    after, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(after, before)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"turn_gain": 0.0}, r"turn_gain=0.0: must be a finite number > 0"),
        ({"turn_gain": float("inf")}, r"turn_gain=inf: must be a finite number > 0"),
        ({"turn_gain": True}, r"turn_gain=True: must be a finite number > 0"),
        ({"mirror": "yes"}, r"mirror='yes': must be True or False"),
        ({"use_sde": True}, r"OffsetFramePolicy: use_sde=True is not supported"),
        ({"mirror_by": "left"}, r"mirror_by='left': must be one of \('nearest', 'goal'\)"),
        ({"heading": 1}, r"heading=1: must be True or False"),
        ({"row_set": -1}, r"row_set=-1: must be an int >= 0"),
        ({"row_set": 8.0}, r"row_set=8.0: must be an int >= 0"),
        ({"heading": False, "mirror_by": "goal"}, r"heading=False with mirror_by='goal'"),
    ],
)
def test_bad_arguments_name_the_field(kwargs: dict, match: str) -> None:
    env = unicycle_env()
    with pytest.raises(ValueError, match=match):
        OffsetFramePolicy(env.observation_space, env.action_space, lambda _: 3e-4, **kwargs)


def test_it_needs_the_unicycle_table() -> None:
    env = unicycle_env()
    v0_table = gym.make("RantzerNav-v0").observation_space
    with pytest.raises(ValueError, match="OffsetFramePolicy needs a RantzerNav-v1 table observation"):
        OffsetFramePolicy(v0_table, env.action_space, lambda _: 3e-4)
    with pytest.raises(ValueError, match=r"needs the \(v, omega\) Box of shape \(2,\)"):
        OffsetFramePolicy(env.observation_space, gym.spaces.Box(-1, 1, (3,)), lambda _: 3e-4)


def test_hyperparameter_files_name_it(tmp_path: Path) -> None:
    f = tmp_path / "h.yml"
    f.write_text("RantzerNav-v1:\n  policy: OffsetFramePolicy\n  policy_kwargs: {turn_gain: 2.0, heading: false}\n")
    hp = load_hyperparams(f, "RantzerNav-v1", "ppo")
    assert resolve_policy(hp.policy) is OffsetFramePolicy and hp.policy_kwargs["heading"] is False
    f.write_text("RantzerNav-v1:\n  policy: GoalFramePolicy\n  policy_kwargs: {heading: false}\n")
    with pytest.raises(
        ValueError,
        match=r"policy_kwargs.heading: is an option of OffsetFramePolicy and RecurrentOffsetFramePolicy only",
    ):
        load_hyperparams(f, "RantzerNav-v1", "ppo")
    f.write_text("RantzerNav-v1:\n  policy: RobotFramePolicy\n  policy_kwargs: {turn_gain: 2.0}\n")
    with pytest.raises(
        ValueError,
        match=r"policy_kwargs.turn_gain: is an option of OffsetFramePolicy and RecurrentOffsetFramePolicy only",
    ):
        load_hyperparams(f, "RantzerNav-v1", "ppo")
