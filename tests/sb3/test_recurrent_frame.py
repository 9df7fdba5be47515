"""RecurrentOffsetFramePolicy (OffsetFramePolicy with sb3-contrib's LSTM, for RecurrentPPO): the frame and the
offset-point map of each observation, log-probabilities that agree between acting and training, a memory that
changes the action, save/load, the bench's state passing and its input checks."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch as th
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.type_aliases import RNNStates

import rantzer_envs  # noqa: F401  (registers the envs)
from rantzer_envs.bench import BenchConfig, run
from rantzer_envs.bench.actors import _PredictActor
from rantzer_envs.sb3.hyperparams import algo_class, load_hyperparams, resolve_policy
from rantzer_envs.sb3.recurrent_frame import RecurrentOffsetFramePolicy
from rantzer_envs.sb3.robot_frame import OffsetFramePolicy
from tests.sb3.unicycle_models import reflect_table, unicycle_env, unicycle_observations

GAIN = 2.5


def _model(seed: int = 0, mirror_by: str = "goal") -> RecurrentPPO:
    kwargs = {
        "net_arch": {"pi": [16], "vf": [16]},
        "lstm_hidden_size": 8,
        "turn_gain": GAIN,
        "mirror_by": mirror_by,
        "log_std_init": -0.5,
    }
    env = unicycle_env()
    return RecurrentPPO(
        RecurrentOffsetFramePolicy, env, policy_kwargs=kwargs, n_steps=32, batch_size=32, seed=seed, device="cpu"
    )


def _zero_states(model: RecurrentPPO, n: int) -> RNNStates:
    shape = (model.policy.lstm_actor.num_layers, n, model.policy.lstm_actor.hidden_size)
    zeros = th.zeros(shape)
    return RNNStates((zeros, zeros.clone()), (zeros.clone(), zeros.clone()))


def test_evaluate_actions_agrees_with_the_sampled_log_probabilities() -> None:
    model = _model()
    obs = th.as_tensor(unicycle_observations())
    n = obs.shape[0]
    starts = th.ones(n)
    actions, _, log_prob, _ = model.policy(obs, _zero_states(model, n), starts)
    _, again, entropy = model.policy.evaluate_actions(obs, actions, _zero_states(model, n), starts)
    np.testing.assert_allclose(again.detach().numpy(), log_prob.detach().numpy(), rtol=1e-5, atol=1e-5)
    assert entropy is None  # PPO then uses the sample estimate -log_prob
    assert float(th.linalg.vector_norm(actions / th.tensor([1.0, GAIN]), dim=1).max()) < 1.0  # u in the unit disk


def test_from_a_fresh_memory_it_is_the_mirrored_offset_point_policy() -> None:
    """Reflecting the scene about the heading reflects the turn and keeps the speed (the frame, the mirror and the
    map are OffsetFramePolicy's); and the distribution is built on each observation's own frame."""
    model = _model(seed=5)
    obs = unicycle_observations(100)
    assert np.all(np.abs(obs[:, 1]) > 1e-6)
    starts = np.ones(len(obs), dtype=bool)
    a, _ = model.predict(obs, episode_start=starts, deterministic=True)
    b, _ = model.predict(reflect_table(obs), episode_start=starts, deterministic=True)
    np.testing.assert_allclose(b[:, 0], a[:, 0], atol=1e-5)
    np.testing.assert_allclose(b[:, 1], -a[:, 1], atol=1e-5)


def test_the_memory_changes_the_action() -> None:
    """The same observation answered after another history gives another action: the policy is not memoryless."""
    model = _model(seed=1)
    obs = unicycle_observations(12)
    state = None
    for k in range(len(obs) - 1):
        _, state = model.predict(obs[k : k + 1], state=state, episode_start=np.array([k == 0]), deterministic=True)
    after, _ = model.predict(obs[-1:], state=state, episode_start=np.array([False]), deterministic=True)
    fresh, _ = model.predict(obs[-1:], episode_start=np.array([True]), deterministic=True)
    assert not np.allclose(after, fresh, atol=1e-6)


def test_a_distribution_needs_itsunicycle_observations() -> None:
    model = _model()
    with pytest.raises(RuntimeError, match="needs its observations"):
        model.policy._get_action_dist_from_latent(th.zeros(1, 16))


def test_save_and_load_keep_the_policy(tmp_path: Path) -> None:
    model = _model(seed=2)
    model.learn(64)
    obs = unicycle_observations(6)
    starts = np.ones(len(obs), dtype=bool)
    before, state = model.predict(obs, episode_start=starts, deterministic=True)
    model.save(tmp_path / "m.zip")
    loaded = RecurrentPPO.load(tmp_path / "m.zip", device="cpu")
    assert isinstance(loaded.policy, RecurrentOffsetFramePolicy) and loaded.policy.turn_gain == GAIN
    assert loaded.policy.mirror_by == "goal" and loaded.policy.lstm_actor.hidden_size == 8
    after, again = loaded.predict(obs, episode_start=starts, deterministic=True)
    np.testing.assert_array_equal(after, before)
    np.testing.assert_array_equal(again[0], state[0])


def test_the_bench_carries_its_memory_from_step_to_step(tmp_path: Path) -> None:
    """The bench's actor of a ``predict`` object passes the LSTM state on: its actions over a batch of episodes
    equal ``predict`` called by hand with the state, step by step; and ``rantzer bench`` plays the zip."""
    model = _model(seed=3)
    model.learn(64)
    path = tmp_path / "lstm.zip"
    model.save(path)
    loaded = RecurrentPPO.load(path, device="cpu")
    obs = unicycle_observations(15).reshape(5, 3, -1)
    actor = _PredictActor(loaded, rows=3, batched=True)
    state = None
    for k in range(5):
        by_hand, state = loaded.predict(obs[k], state=state, episode_start=np.full(3, k == 0), deterministic=True)
        np.testing.assert_array_equal(actor(obs[k]), by_hand.astype(np.float64))
    fresh, _ = loaded.predict(obs[4], episode_start=np.ones(3, dtype=bool), deterministic=True)
    assert not np.allclose(fresh, by_hand, atol=1e-6)  # so the comparison above saw the memory
    spec = f"sb3:RecurrentPPO:{path}"
    config = BenchConfig(
        suites=["random"], episodes=3, policies=[spec], seed=0, workers=1, env_args={"kinematics": "unicycle"}
    )
    rows = [r for r in run(dataclasses.replace(config, plots=False)).episodes if r.policy == spec]
    assert len(rows) == 3 and all(r.steps > 0 for r in rows)


def test_hyperparameter_files_tie_it_to_ppo_lstm(tmp_path: Path) -> None:
    f = tmp_path / "h.yml"
    f.write_text(
        "RantzerNav-v1:\n  policy: RecurrentOffsetFramePolicy\n"
        "  policy_kwargs: {turn_gain: 2.0, lstm_hidden_size: 32, enable_critic_lstm: false}\n"
    )
    hp = load_hyperparams(f, "RantzerNav-v1", "ppo_lstm")
    assert resolve_policy(hp.policy) is RecurrentOffsetFramePolicy and hp.policy_kwargs["lstm_hidden_size"] == 32
    assert algo_class("ppo_lstm") is RecurrentPPO
    with pytest.raises(ValueError, match=r"RecurrentOffsetFramePolicy is the policy of algo ppo_lstm"):
        load_hyperparams(f, "RantzerNav-v1", "ppo")
    f.write_text("RantzerNav-v1:\n  policy: OffsetFramePolicy\n  policy_kwargs: {lstm_hidden_size: 32}\n")
    with pytest.raises(ValueError, match=r"lstm_hidden_size: is an option of RecurrentOffsetFramePolicy only"):
        load_hyperparams(f, "RantzerNav-v1", "ppo")
    f.write_text("RantzerNav-v1:\n  policy: OffsetFramePolicy\n")
    with pytest.raises(ValueError, match=r"policy='OffsetFramePolicy' with algo 'ppo_lstm'"):
        load_hyperparams(f, "RantzerNav-v1", "ppo_lstm")
    with pytest.raises(ValueError, match=r"algo='a2c': must be one of"):
        algo_class("a2c")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"turn_gain": 0.0}, r"turn_gain=0.0: must be a finite number > 0"),
        ({"shared_lstm": True}, r"shared_lstm=True is not supported"),
        ({"use_sde": True}, r"RecurrentOffsetFramePolicy: use_sde=True is not supported"),
        ({"mirror_by": "left"}, r"mirror_by='left': must be one of"),
    ],
)
def test_bad_arguments_name_the_field(kwargs: dict, match: str) -> None:
    env = unicycle_env()
    with pytest.raises(ValueError, match=match):
        RecurrentOffsetFramePolicy(env.observation_space, env.action_space, lambda _: 3e-4, **kwargs)


def test_it_shares_the_memoryless_policys_features() -> None:
    """From a fresh memory the features are OffsetFramePolicy's (the same extractor class and arguments)."""
    env = unicycle_env()
    lstm = RecurrentOffsetFramePolicy(env.observation_space, env.action_space, lambda _: 3e-4, row_set=4)
    flat = OffsetFramePolicy(env.observation_space, env.action_space, lambda _: 3e-4, row_set=4)
    assert type(lstm.features_extractor) is type(flat.features_extractor)
    assert lstm.features_extractor.features_dim == flat.features_extractor.features_dim
