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
    env = gym.make_vec("RantzerNav-v0", num_envs=8, vectorization_mode="vector_entry_point", report_gains=("paper",))
    obs, info = env.reset(seed=900_000)
    teacher = AnalyticNavPolicy.for_vector_env(env, "paper")
    teacher.update_gains(info, "paper")  # the same gains as bound from the scenes
    xs, ys = [], []
    while sum(len(x) for x in xs) < n:
        a = teacher.predict(obs)[0]
        xs.append(obs.copy())
        ys.append(a)
        obs, _, _, _, info = env.step(a)
        teacher.update_gains(info, "paper")  # the rows this step auto-reset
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


def test_the_teacher_acts_with_the_gain_of_each_rows_current_scene(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every teacher label of a row is computed with the paper gain of the scene that row holds.

    Rows end every 15 steps (truncation) and the batched env resets them on the next step (NEXT_STEP
    autoreset): a gain rebound from ``scene_at`` on that step is the old scene's, and stays wrong after it.
    """
    from rantzer_envs.envs.nav.legacy_v0.vector import RantzerNavV0VectorEnv
    from rantzer_envs.policies.analytic_nav import scene_gain

    teachers: list[AnalyticNavPolicy] = []
    original_predict = AnalyticNavPolicy.predict
    original_step = RantzerNavV0VectorEnv.step  # the batched env of RantzerNav-v0, which dagger runs below
    memo: dict[int, tuple[object, float]] = {}
    checked: list[int] = []

    def predict(self: AnalyticNavPolicy, obs: np.ndarray, *args: object, **kwargs: object) -> tuple:
        if not teachers or teachers[-1] is not self:
            teachers.append(self)
        return original_predict(self, obs, *args, **kwargs)

    def step(self: RantzerNavV0VectorEnv, actions: object) -> tuple:
        # the observations the teacher labelled are those of the scenes the rows hold now
        k_a = np.broadcast_to(np.asarray(teachers[-1].k_a), (self.num_envs,))
        for i in range(self.num_envs):
            scene = self.scene_at(i)
            if id(scene) not in memo or memo[id(scene)][0] is not scene:  # ids of collected scenes recur
                memo[id(scene)] = (scene, scene_gain(scene, "paper"))
            want = memo[id(scene)][1]
            assert k_a[i] == pytest.approx(want, rel=1e-12), f"row {i}, step {len(checked)}: stale gain"
        checked.append(1)
        return original_step(self, actions)

    monkeypatch.setattr(AnalyticNavPolicy, "predict", predict)
    monkeypatch.setattr(RantzerNavV0VectorEnv, "step", step)
    cfg = PretrainConfig(iterations=1, steps=50, epochs=1, batch_size=256)
    dagger(_model(), "RantzerNav-v0", 3, 11, cfg, env_kwargs={"max_episode_steps": 15})
    assert len(checked) == 50 and len(teachers) == 1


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
