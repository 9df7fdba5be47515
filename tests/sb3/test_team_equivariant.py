"""The equivariant team policy (rantzer_envs.sb3.team_equivariant): permutations, padding, rotations, the unit
disc, the log-probabilities SB3 trains on, save/load across team sizes, and bad arguments."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from rantzer_envs import formation_v1
from rantzer_envs.sb3.hyperparams import resolve_policy
from rantzer_envs.sb3.mixed_vec_env import MixedFormationVecEnv, parse_mix
from rantzer_envs.sb3.team_equivariant import TeamEquivariantExtractor, TeamEquivariantPolicy, direction, squash
from rantzer_envs.sb3.team_policy import layout_of
from tests.sb3.team_observations import shuffle_rows, team_observations

LAYOUT = {"max_degree": 8, "max_sensed": 16, "max_obstacles": 4, "goal_flag": True}
#: The fields of a table observation that hold (dx, dy) pairs, and their row widths.
VECTOR_FIELDS = (("errors", 2), ("robots", 3), ("obstacles", 4), ("walls", 3), ("goal", 2))


def _policy(seed: int = 0, **kw: object) -> TeamEquivariantPolicy:
    torch.manual_seed(seed)
    env = formation_v1.batched_env(1, autoreset=False, shape="random", num_robots=4, **LAYOUT)
    policy = TeamEquivariantPolicy(
        env.single_observation_space, env.single_action_space, lambda _: 3e-4, layout=LAYOUT, **kw
    )
    # the last layers start small (an untrained policy barely moves); make them as large as the others so that
    # the tests below see every term of the messages
    for extractor in {id(e): e for e in (policy.pi_features_extractor, policy.vf_features_extractor)}.values():
        for mlp in (extractor.message, extractor.own_message):
            torch.nn.init.normal_(mlp[-1].weight, std=1.0)
    return policy


def _observations(n: int, **kw: object) -> np.ndarray:
    return team_observations(n, LAYOUT, **kw)


def _mean(policy: TeamEquivariantPolicy, obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return policy.get_distribution(torch.as_tensor(obs)).distribution.mean.numpy()


def _rotated(obs: np.ndarray, theta: float) -> np.ndarray:
    """Every (dx, dy) pair of the observations turned by ``theta`` (flags, radii and padding unchanged)."""
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]], dtype=np.float32)
    lay = layout_of(LAYOUT)
    out = obs.copy()
    for name, width in VECTOR_FIELDS:
        block = out[:, lay.slices[name]].reshape(obs.shape[0], -1, width)
        block[..., 0:2] = block[..., 0:2] @ rot.T
        out[:, lay.slices[name]] = block.reshape(obs.shape[0], -1)
    return out


def _shuffled(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return shuffle_rows(obs, LAYOUT, rng)


@pytest.mark.parametrize(("n", "kw"), [(3, {"task": "goal", "obstacles": 12}), (8, {}), (32, {})])
def test_rotating_the_world_rotates_the_action(n: int, kw: dict[str, object]) -> None:
    policy = _policy()
    obs = _observations(n, **kw)
    mean = _mean(policy, obs)
    assert np.abs(mean).max() > 1e-2  # the policy does act
    for theta in (0.3, np.pi / 2, 2.5):
        c, s = np.cos(theta), np.sin(theta)
        expected = mean @ np.array([[c, -s], [s, c]]).T
        np.testing.assert_allclose(_mean(policy, _rotated(obs, theta)), expected, atol=2e-5, rtol=0)


def test_the_policy_is_not_reflection_equivariant() -> None:
    """The turned messages (R90) may learn a handedness: mirroring every offset need not mirror the action."""
    policy = _policy()
    obs = _observations(8)
    lay = layout_of(LAYOUT)
    mirrored = obs.copy()
    for name, width in VECTOR_FIELDS:
        block = mirrored[:, lay.slices[name]].reshape(obs.shape[0], -1, width)
        block[..., 1] *= -1.0
        mirrored[:, lay.slices[name]] = block.reshape(obs.shape[0], -1)
    a, b = _mean(policy, obs), _mean(policy, mirrored)
    assert np.abs(b - a * np.array([1.0, -1.0])).max() > 1e-3


@pytest.mark.parametrize("n", [3, 16])
def test_actions_do_not_depend_on_the_order_of_rows_or_on_padding(n: int) -> None:
    policy = _policy()
    obs = _observations(n, **({"task": "goal", "obstacles": 12} if n == 3 else {}))
    shuffled = _shuffled(obs, np.random.default_rng(1))
    assert not np.array_equal(obs, shuffled)
    np.testing.assert_allclose(_mean(policy, obs), _mean(policy, shuffled), atol=1e-5, rtol=0)
    lay = layout_of(LAYOUT)
    noisy = obs.copy()
    for r in range(obs.shape[0]):
        v = lay.views(noisy[r : r + 1])
        v["errors"][0][v["neighbour_valid"][0] < 0.5] = 5.0
        rows = v["robots"][0]
        rows[rows[:, 2] < 0.5, 0:2] = -3.0
        orows = v["obstacles"][0]
        orows[orows[:, 3] < 0.5, 0:3] = 2.0
    np.testing.assert_allclose(_mean(policy, obs), _mean(policy, noisy), atol=1e-5, rtol=0)


def test_the_mean_lies_in_the_unit_disc_and_the_squash_is_smooth_at_zero() -> None:
    policy = _policy(mean_scale=50.0)
    mean = _mean(policy, _observations(8))
    norms = np.linalg.norm(mean, axis=1)
    assert np.all(norms <= 1.0 + 1e-6) and norms.max() > 0.9  # float32 rounds tanh(50) to 1
    m = torch.tensor([[1e-8, -2e-8], [3e-3, 4e-3], [30.0, 40.0]], dtype=torch.float64)
    out = squash(m)
    torch.testing.assert_close(out[:2], m[:2], atol=1e-8, rtol=1e-4)
    torch.testing.assert_close(out[2], torch.tensor([0.6, 0.8], dtype=torch.float64) * np.tanh(50.0))
    d = direction(torch.tensor([[3.0, 4.0], [0.0, 0.0]]))
    torch.testing.assert_close(d[0], torch.tensor([0.6, 0.8]), atol=1e-5, rtol=0)
    assert torch.all(d[1] == 0)


def test_evaluate_actions_gives_the_log_probabilities_of_the_sampled_actions() -> None:
    policy = _policy()
    obs = torch.as_tensor(_observations(5, task="goal", obstacles=8))
    with torch.no_grad():
        actions, values, log_prob = policy(obs)
        v2, lp2, entropy = policy.evaluate_actions(obs, actions)
    torch.testing.assert_close(values, v2)
    torch.testing.assert_close(log_prob, lp2)
    assert entropy is not None and entropy.shape == log_prob.shape
    # and the critic is the value head on the context: predict_values agrees with forward
    with torch.no_grad():
        torch.testing.assert_close(policy.predict_values(obs), values)


def test_a_saved_policy_loads_and_acts_on_thirty_two_robots(tmp_path: Path) -> None:
    from stable_baselines3 import PPO

    kwargs = dict(shape="random", num_robots=4, **LAYOUT)
    venv = MixedFormationVecEnv(parse_mix([{"n_copies": 2, "num_robots": 4}], kwargs), seed=0)
    model = PPO(
        resolve_policy("TeamEquivariantPolicy"), venv, n_steps=8, batch_size=16, n_epochs=1, device="cpu", seed=0,
        policy_kwargs={"layout": LAYOUT, "mean_scale": 3.0, "net_arch": {"pi": [], "vf": [32]}},
    )  # fmt: skip
    before = [p.detach().clone() for p in model.policy.features_extractor.message.parameters()]
    model.learn(32)
    after = list(model.policy.features_extractor.message.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(after, before))  # the message MLP is trained
    model.save(tmp_path / "team.zip")
    loaded = PPO.load(tmp_path / "team.zip", device="cpu")
    assert isinstance(loaded.policy, TeamEquivariantPolicy) and loaded.policy.mean_scale == 3.0
    env = formation_v1.batched_env(1, autoreset=False, shape="random", num_robots=32, **LAYOUT)
    obs, _ = env.reset(seed=7)
    for _ in range(3):
        actions, _ = loaded.predict(obs.reshape(32, -1), deterministic=True)
        expected, _ = model.predict(obs.reshape(32, -1), deterministic=True)
        assert actions.shape == (32, 2) and np.all(np.linalg.norm(actions, axis=1) <= 1.0)
        np.testing.assert_allclose(actions, expected, atol=1e-6)
        obs, *_ = env.step(actions.reshape(1, 32, 2))


def test_bad_arguments_name_the_field() -> None:
    env = formation_v1.batched_env(1, autoreset=False, shape="random", num_robots=4, **LAYOUT)
    obs_space, act_space = env.single_observation_space, env.single_action_space
    with pytest.raises(ValueError, match="mean_scale=-1"):
        TeamEquivariantPolicy(obs_space, act_space, lambda _: 1e-3, layout=LAYOUT, mean_scale=-1)
    with pytest.raises(ValueError, match=r"net_arch.pi=\[64\]: must be empty"):
        TeamEquivariantPolicy(obs_space, act_space, lambda _: 1e-3, layout=LAYOUT, net_arch={"pi": [64], "vf": [8]})
    with pytest.raises(ValueError, match=r"layout: unknown key\(s\) \['max_robots'\]"):
        TeamEquivariantPolicy(obs_space, act_space, lambda _: 1e-3, layout={"max_robots": 3})
    small = formation_v1.batched_env(1, autoreset=False, shape="random", num_robots=4, max_degree=8)
    with pytest.raises(ValueError, match="observation_space: size"):
        TeamEquivariantExtractor(small.single_observation_space, layout=LAYOUT)
    uni = formation_v1.batched_env(1, autoreset=False, shape="random", num_robots=4, kinematics="unicycle", **LAYOUT)
    assert uni.single_action_space.shape == (2,)  # (v, omega): the same shape, but not a velocity in the plane
    from gymnasium import spaces

    with pytest.raises(ValueError, match="action_space="):
        TeamEquivariantPolicy(obs_space, spaces.Box(-1, 1, (3,)), lambda _: 1e-3, layout=LAYOUT)
