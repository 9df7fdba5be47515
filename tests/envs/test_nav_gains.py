"""``info["gains"]``: the paper gain of each row's current scene, at every (auto-)reset; the env computes no other."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rantzer_envs  # noqa: F401  (registers the ids)
from rantzer_envs.envs.nav.gains import GainReporter, scene_gains
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy, scene_gain

pytestmark = pytest.mark.filterwarnings("ignore:.*out of date:DeprecationWarning")


@pytest.mark.parametrize("env_id", ["RantzerNav-v1", "RantzerNav-v0"])
def test_single_env_reports_the_scene_gains_at_reset(env_id: str) -> None:
    env = gym.make(env_id, report_gains=("paper",), max_episode_steps=5)
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        scene = env.unwrapped.scene
        assert info["gains"] == {"paper": scene_gain(scene, "paper")}
        _, _, _, _, step_info = env.step(np.zeros(2, dtype=np.float32))
        assert "gains" not in step_info  # the gains change only with the scene
    plain = gym.make(env_id)
    assert "gains" not in plain.reset(seed=0)[1]  # nothing computed unless asked


def test_a_fixed_scene_is_computed_once() -> None:
    reporter = GainReporter(("paper",))
    env = gym.make("RantzerNav-v1", scene="gap-trap")
    scene = env.unwrapped.scene
    first = reporter.gains(scene, fixed=True)
    first["paper"] = -1.0  # the caller's copy
    assert reporter.gains(scene, fixed=True) == scene_gains(scene, ("paper",))


def test_batched_env_reports_gains_as_sync_vector_env_does() -> None:
    """Reset infos and the infos of every step that auto-resets rows, with the mask of those rows."""
    kw = {"report_gains": ("paper",), "max_episode_steps": 7}
    native = gym.make_vec("RantzerNav-v1", num_envs=3, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec("RantzerNav-v1", num_envs=3, vectorization_mode="sync", **kw)
    _, a = native.reset(seed=4)
    _, b = sync.reset(seed=4)
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(30):
        for infos in (a, b):
            assert ("gains" in infos) == ("gains" in a)
        if "gains" in a:
            seen += 1
            np.testing.assert_array_equal(a["_gains"], b["_gains"])
            np.testing.assert_array_equal(a["gains"]["_paper"], b["gains"]["_paper"])
            np.testing.assert_allclose(a["gains"]["paper"], b["gains"]["paper"], rtol=1e-15)
            for i in np.flatnonzero(a["_gains"]):
                assert a["gains"]["paper"][i] == pytest.approx(scene_gain(native.unwrapped.scene_at(int(i)), "paper"))
        actions = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        a = native.step(actions)[4]
        b = sync.step(actions)[4]
    assert seen >= 4  # the reset and the auto-resets after steps 7, 15, 23


def test_reset_mask_reports_only_the_reset_rows() -> None:
    env = gym.make_vec("RantzerNav-v1", num_envs=3, vectorization_mode="vector_entry_point", report_gains=("paper",))
    env.reset(seed=0)
    _, info = env.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(info["_gains"], [False, True, False])
    assert info["gains"]["paper"][1] == pytest.approx(scene_gain(env.unwrapped.scene_at(1), "paper"))


@pytest.mark.parametrize("value", [("fast",), ("paper", "paper"), 3])
def test_bad_report_gains_is_named(value: object) -> None:
    with pytest.raises(ValueError, match=r"report_gains=.*must be a tuple of distinct names from \('paper',\)"):
        gym.make("RantzerNav-v1", report_gains=value)


def test_the_env_does_not_report_the_auditors_gain() -> None:
    with pytest.raises(
        ValueError, match=r"report_gains=\('paper', 'safe'\): .*'safe' gain is chosen on the policy side"
    ):
        gym.make("RantzerNav-v1", report_gains=("paper", "safe"))


def test_policy_takes_the_row_gains_from_the_infos() -> None:
    env = gym.make_vec(
        "RantzerNav-v1",
        num_envs=4,
        vectorization_mode="vector_entry_point",
        report_gains=("paper",),
        max_episode_steps=3,
    )
    obs, info = env.reset(seed=2)
    base = env.unwrapped
    policy = AnalyticNavPolicy(base.layout, base.scene_at(0).repulsion, 1.0, 1.0)
    with pytest.raises(ValueError, match="reports only the 'paper' gain; bind 'safe' from the scenes"):
        policy.update_gains(info, "safe")
    policy.update_gains(info, "paper")
    for _ in range(8):
        np.testing.assert_allclose(policy.k_a, [scene_gain(base.scene_at(i), "paper") for i in range(4)])
        obs, _, _, _, info = env.step(policy.predict(obs)[0])
        policy.update_gains(info, "paper")
    fresh = AnalyticNavPolicy(base.layout, base.scene_at(0).repulsion, 1.0, 1.0)
    with pytest.raises(ValueError, match="report_gains"):
        fresh.update_gains({"distance": np.zeros(4)}, "paper")  # infos of an env that reports no gains


def test_single_policy_takes_the_gain_from_the_reset_info() -> None:
    env = gym.make("RantzerNav-v1", report_gains=("paper",))
    _, info = env.reset(seed=3)
    policy = AnalyticNavPolicy.for_env(env, 1.0)
    policy.update_gains(info, "paper")
    assert policy.k_a == scene_gain(env.unwrapped.scene, "paper")
