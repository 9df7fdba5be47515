"""The permutation-invariant team policy (rantzer_envs.sb3.team_policy), the mixed VecEnv and the shipped
checkpoint path (save, load, predict)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from rantzer_envs import formation_v1
from rantzer_envs.sb3.mixed_vec_env import MixedFormationVecEnv, parse_mix
from rantzer_envs.sb3.team_policy import FormationSetExtractor, TeamSetPolicy, layout_of, masked_pool
from tests.sb3.team_observations import shuffle_rows, team_observations

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = {"max_degree": 8, "max_sensed": 16, "max_obstacles": 4, "goal_flag": True}


def _policy(seed: int = 0) -> TeamSetPolicy:
    torch.manual_seed(seed)
    env = formation_v1.batched_env(1, autoreset=False, shape="random", num_robots=4, **LAYOUT)
    return TeamSetPolicy(
        env.single_observation_space, env.single_action_space, lambda _: 3e-4, layout=LAYOUT, log_std_init=-0.5
    )


def _observations(n: int, **kw: object) -> np.ndarray:
    return team_observations(n, LAYOUT, **kw)


def _act(policy: TeamSetPolicy, obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return policy._predict(torch.as_tensor(obs), deterministic=True).numpy()


def _shuffle_rows(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return shuffle_rows(obs, LAYOUT, rng)


@pytest.mark.parametrize("n", [3, 32])
def test_actions_do_not_depend_on_the_order_of_rows(n: int) -> None:
    policy = _policy()
    kw = {"task": "goal", "obstacles": 12} if n == 3 else {}
    obs = _observations(n, **kw)
    shuffled = _shuffle_rows(obs, np.random.default_rng(1))
    assert not np.array_equal(obs, shuffled)  # the rows did move
    a, b = _act(policy, obs), _act(policy, shuffled)
    assert a.shape == (obs.shape[0], 2) and np.all(np.isfinite(a))
    np.testing.assert_allclose(a, b, atol=1e-6, rtol=0)
    # and the features are not constant: another observation gives another action
    assert np.abs(a[0] - a[1]).max() > 1e-4


def test_padding_rows_are_ignored() -> None:
    policy = _policy()
    obs = _observations(3)
    lay = layout_of(LAYOUT)
    noisy = obs.copy()
    for r in range(obs.shape[0]):
        v = lay.views(noisy[r : r + 1])
        invalid = v["neighbour_valid"][0] < 0.5
        v["errors"][0][invalid] = 5.0  # garbage in slots the flags mark empty
        rows = v["robots"][0]
        rows[rows[:, 2] < 0.5, 0:2] = -3.0
    np.testing.assert_allclose(_act(policy, obs), _act(policy, noisy), atol=1e-6, rtol=0)


def test_masked_pool_of_no_valid_row_is_zero() -> None:
    h = torch.randn(2, 5, 3)
    mask = torch.zeros(2, 5, dtype=torch.bool)
    mask[1, 2] = True
    out = masked_pool(h, mask, 1.0)
    assert torch.all(out[0] == 0)
    torch.testing.assert_close(out[1], torch.cat([h[1, 2], h[1, 2]]))


def test_extractor_rejects_an_observation_of_another_layout() -> None:
    env = formation_v1.batched_env(1, autoreset=False, shape="random", num_robots=4, max_degree=8)
    with pytest.raises(ValueError, match="observation_space: size"):
        FormationSetExtractor(env.single_observation_space, layout=LAYOUT)
    with pytest.raises(ValueError, match=r"layout\.max_sensed=0"):
        layout_of({"max_sensed": 0})


def test_mixed_vec_env_slots_and_seeds() -> None:
    groups = parse_mix(
        [{"n_copies": 2, "num_robots": 3}, {"n_copies": 1, "num_robots": 5, "task": "goal", "obstacles": 4}],
        {"formation": "random", "shape": "random", **LAYOUT},
    )
    venv = MixedFormationVecEnv(groups, seed=10)
    assert venv.num_envs == 2 * 3 + 5 and venv.n_copies == 3
    obs = venv.reset()
    assert obs.shape == (11, layout_of(LAYOUT).size)
    # group 1's copy 0 is seeded 10 + 2 (after group 0's two copies): its own engine reset with 12 gives it
    alone = formation_v1.batched_env(1, autoreset=False, **groups[1][1])
    ref, _ = alone.reset(seed=12)
    np.testing.assert_array_equal(obs[6:], ref[0])
    obs, rewards, dones, infos = venv.step(np.zeros((11, 2), dtype=np.float32))
    assert rewards.shape == dones.shape == (11,) and len(infos) == 11
    assert venv.get_attr("num_agents", [0, 6]) == [3, 5]
    with pytest.raises(ValueError, match="observation sizes differ"):
        MixedFormationVecEnv([(1, {"shape": "random", "num_robots": 3}), (1, {"shape": "random", "num_robots": 6})])
    with pytest.raises(ValueError, match=r"mix\[0\].n_copies=0"):
        parse_mix([{"n_copies": 0}], {})


def test_time_penalty_is_subtracted_from_every_reward() -> None:
    groups = [(2, {"shape": "random", "num_robots": 3, **LAYOUT})]
    plain, taxed = MixedFormationVecEnv(groups, seed=4), MixedFormationVecEnv(groups, seed=4, time_penalty=0.25)
    plain.reset()
    taxed.reset()
    actions = np.full((6, 2), 0.5, dtype=np.float32)
    r0, r1 = plain.step(actions)[1], taxed.step(actions)[1]
    np.testing.assert_allclose(r1, r0 - 0.25, atol=1e-6)
    with pytest.raises(ValueError, match="time_penalty=-1"):
        MixedFormationVecEnv(groups, time_penalty=-1)


def test_mean_scale_scales_the_mean_action() -> None:
    obs = torch.as_tensor(_observations(3))
    policy = _policy()
    scaled = _policy()
    scaled.mean_scale = 4.0
    with torch.no_grad():
        m1 = policy.get_distribution(obs).distribution.mean
        m4 = scaled.get_distribution(obs).distribution.mean
    torch.testing.assert_close(m4, 4.0 * m1)
    with pytest.raises(ValueError, match="mean_scale=0"):
        TeamSetPolicy(policy.observation_space, policy.action_space, lambda _: 1e-3, layout=LAYOUT, mean_scale=0)


def test_a_saved_skip_policy_loads_and_acts_on_sixteen_robots(tmp_path: Path) -> None:
    """PPO with the skip path, saved and loaded, acts through ``predict`` on a team size it was not built on (the
    path SB3's ``predict`` takes, ``get_distribution``, is not the training one)."""
    from stable_baselines3 import PPO

    kwargs = dict(shape="random", num_robots=4, **LAYOUT)
    venv = MixedFormationVecEnv(parse_mix([{"n_copies": 2, "num_robots": 4}], kwargs), seed=0)
    model = PPO(
        TeamSetPolicy, venv, n_steps=8, batch_size=16, n_epochs=1, device="cpu", seed=0,
        policy_kwargs={"layout": LAYOUT, "skip": True, "mean_scale": 2.0},
    )  # fmt: skip
    model.learn(16)
    model.save(tmp_path / "team.zip")
    loaded = PPO.load(tmp_path / "team.zip", device="cpu")
    assert isinstance(loaded.policy, TeamSetPolicy) and loaded.policy.skip
    torch.testing.assert_close(loaded.policy.skip_gains, model.policy.skip_gains)
    env = formation_v1.batched_env(2, autoreset=False, shape="random", num_robots=16, **LAYOUT)
    obs, _ = env.reset(seed=1_000_000)
    for _ in range(3):
        actions, _ = loaded.predict(obs.reshape(32, -1), deterministic=True)
        expected, _ = model.predict(obs.reshape(32, -1), deterministic=True)
        assert actions.shape == (32, 2) and np.all(np.abs(actions) <= 1.0)
        np.testing.assert_allclose(actions, expected, atol=1e-6)
        obs, *_ = env.step(actions.reshape(2, 16, 2))


def test_precision_shaping_adds_the_log_error_potential_difference() -> None:
    groups = [(2, {"shape": "random", "num_robots": 3, **LAYOUT})]
    plain, shaped = MixedFormationVecEnv(groups, seed=4), MixedFormationVecEnv(groups, seed=4, precision_shaping=2.0)
    obs0 = plain.reset()
    np.testing.assert_array_equal(shaped.reset(), obs0)
    lay = layout_of(LAYOUT)
    errors = obs0[:, lay.slices["errors"]].reshape(6, -1, 2)
    r = np.where(obs0[:, lay.slices["neighbour_valid"]] > 0.5, np.linalg.norm(errors, axis=-1), 0).max(axis=1)
    np.testing.assert_allclose(shaped.precision_potential(obs0), -np.log(0.01 + r), rtol=1e-6)
    actions = np.random.default_rng(0).uniform(-1, 1, (6, 2)).astype(np.float32)
    obs1, r0, *_ = plain.step(actions)
    _, r1, *_ = shaped.step(actions)
    expected = r0 + 2.0 * (shaped.precision_potential(obs1) - shaped.precision_potential(obs0))
    np.testing.assert_allclose(r1, expected, atol=1e-5)
    assert np.abs(r1 - r0).max() > 1e-4  # the term is there
    with pytest.raises(ValueError, match=r"precision_shaping=-0\.5"):
        MixedFormationVecEnv(groups, precision_shaping=-0.5)


def test_precision_shaping_at_an_episode_end_uses_the_terminal_observation() -> None:
    groups = [(1, {"shape": "random", "num_robots": 3, "max_cycles": 2, **LAYOUT})]
    venv = MixedFormationVecEnv(groups, seed=1, precision_shaping=1.0)
    plain = MixedFormationVecEnv(groups, seed=1)
    venv.reset()
    plain.reset()
    zero = np.zeros((3, 2), dtype=np.float32)
    venv.step(zero)
    plain.step(zero)
    _, shaped, dones, infos = venv.step(zero)
    _, base, *_ = plain.step(zero)
    assert dones.all()
    # standing still: the terminal observation's errors are the previous step's, so the potential term is 0
    np.testing.assert_allclose(shaped, base, atol=1e-6)
    assert all("terminal_observation" in i for i in infos)


def test_clearance_shaping_is_a_barrier_of_the_sensed_rows() -> None:
    from rantzer_envs.sb3.mixed_vec_env import CLEARANCE_EPS

    groups = [(1, {"shape": "random", "num_robots": 3, **LAYOUT})]
    venv = MixedFormationVecEnv(groups, seed=0, clearance_shaping=1.0)
    obs = venv.reset()
    cfg = venv.groups[0].engine.config
    pair, radius = 2 * cfg.spec.robot_radius / cfg.length_scale, cfg.spec.robot_radius / cfg.length_scale
    reach = cfg.spec.sensing_range / cfg.length_scale
    lay = layout_of(LAYOUT)
    probe = np.zeros((3, obs.shape[1]), dtype=np.float32)
    v = lay.views(probe)
    v["robots"][0][0] = (pair, 0.0, 1.0)  # in contact
    v["robots"][1][0] = (0.0, reach, 1.0)  # at the edge of the sensing range
    v["walls"][2][0] = (-(radius + 0.5 * (reach - radius)), 0.0, 1.0)  # halfway into the range
    v["robots"][2][1] = (9.0, 9.0, 0.0)  # a padded row counts for nothing
    psi = venv.clearance_potential(probe)
    np.testing.assert_allclose(psi, [np.log(CLEARANCE_EPS / (reach - pair)), 0.0, np.log(0.5)], rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="clearance_shaping=-1"):
        MixedFormationVecEnv(groups, clearance_shaping=-1)
