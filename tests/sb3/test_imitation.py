"""DAgger warm start: config checks, the fit moves the actor to the teacher, freezing the actor works."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy
from rantzer_envs.sb3.goal_frame import GoalFramePolicy
from rantzer_envs.sb3.hyperparams import load_hyperparams
from rantzer_envs.sb3.imitation import PretrainConfig, dagger, set_actor_trainable


def _model() -> PPO:
    env = gym.make("RantzerNav-v0")
    kw = {"net_arch": {"pi": [32, 32], "vf": [32, 32]}}
    return PPO(GoalFramePolicy, env, n_steps=64, batch_size=64, n_epochs=1, device="cpu", seed=0, policy_kwargs=kw)


def _held_out(n: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Observations of teacher rollouts on seeds the DAgger run never sees, with the teacher's actions."""
    env = gym.make_vec("RantzerNav-v0", num_envs=8, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=900_000)
    teacher = AnalyticNavPolicy.for_vector_env(env, "paper")
    xs, ys = [], []
    ended = np.zeros(8, dtype=bool)
    while sum(len(x) for x in xs) < n:
        if ended.any():
            rows = np.flatnonzero(ended)
            teacher.bind_rows([env.unwrapped.scene_at(int(i)) for i in rows], "paper", rows=rows)
        a = teacher.predict(obs)[0]
        xs.append(obs.copy())
        ys.append(a)
        obs, _, term, trunc, _ = env.step(a)
        ended = term | trunc
    return np.concatenate(xs)[:n], np.concatenate(ys)[:n]


def test_dagger_fits_the_teacher_and_sets_the_noise() -> None:
    model = _model()
    obs, target = _held_out()

    def error() -> float:
        with th.no_grad():
            pred = model.policy.get_distribution(th.as_tensor(obs)).mode().numpy()
        return float(np.mean(np.sum((pred - target) ** 2, axis=1)))

    before = error()
    cfg = PretrainConfig(iterations=3, steps=64, epochs=3, batch_size=128, log_std=-1.2)
    report = dagger(model, "RantzerNav-v0", 4, 7, cfg)
    after = error()
    assert after < 0.5 * before, (before, after)
    assert report["env_steps"] == 3 * 64 * 4
    its = report["iterations"]
    assert [it["teacher_fraction"] for it in its] == [1.0, 0.5, 0.0]
    assert [it["samples"] for it in its] == [256, 512, 768]
    np.testing.assert_allclose(model.policy.log_std.detach().numpy(), -1.2)


def test_frozen_actor_does_not_move_while_the_critic_trains() -> None:
    model = _model()
    set_actor_trainable(model, False)
    actor = [p.detach().clone() for p in model.policy.action_net.parameters()]
    critic = [p.detach().clone() for p in model.policy.value_net.parameters()]
    model.learn(128)
    assert all(th.equal(p, a) for p, a in zip(model.policy.action_net.parameters(), actor))
    assert not all(th.equal(p, c) for p, c in zip(model.policy.value_net.parameters(), critic))
    set_actor_trainable(model, True)
    assert all(p.requires_grad for p in model.policy.parameters())


@pytest.mark.parametrize(
    ("block", "match"),
    [
        ({"teacher": "ppo:x"}, r"pretrain.teacher='ppo:x': must be"),
        ({"teacher": "analytic:-1"}, r"pretrain.teacher='analytic:-1'"),
        ({"iterations": 0}, r"pretrain.iterations=0: must be an integer >= 1"),
        ({"learning_rate": 0.0}, r"pretrain.learning_rate"),
        ({"epoch": 3}, r"pretrain: unknown key\(s\) \['epoch'\]"),
    ],
)
def test_bad_pretrain_config_names_the_key(block: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PretrainConfig.coerce(block)


def test_hyperparams_keep_the_pretrain_block(tmp_path: Path) -> None:
    f = tmp_path / "h.yml"
    f.write_text(
        "RantzerNav-v0:\n  policy: GoalFramePolicy\n  normalize: {norm_obs: false}\n  pretrain: {iterations: 2}\n"
    )
    assert load_hyperparams(f, "RantzerNav-v0", "ppo").pretrain == {"iterations": 2}
    # the invalid blocks are in tests/sb3/test_hyperparams.py::test_bad_blocks_name_the_key
