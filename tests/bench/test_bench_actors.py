"""The bench's batched analytic actor and cached gains equal the policy's and the auditor's own code."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.audit import safe_policy_gain
from rantzer_envs.bench.actors import batched_velocity, nav_gain
from rantzer_envs.bench.safe_gains import policy_safe_gain, scene_key
from rantzer_envs.bench.specs import parse_policy
from rantzer_envs.bench.suites import paper_suite
from rantzer_envs.envs.nav_vector import RantzerNavVectorEnv
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy, scene_gain
from rantzer_envs.scenes import gap_trap, paper_fig1


def test_batched_velocity_equals_policy_velocity_row_by_row() -> None:
    env = RantzerNavVectorEnv(num_envs=16)
    obs, _ = env.reset(seed=list(range(1_000_000, 1_000_016)))
    rng = np.random.default_rng(3)
    for _ in range(5):  # a few states away from the starts, some near obstacles
        obs, *_ = env.step(rng.uniform(-1, 1, (16, 2)).astype(np.float32))
    scenes = [env.scene_at(i) for i in range(16)]
    k_a = rng.uniform(0.01, 2.0, 16)
    fast = batched_velocity(obs, env.layout, k_a, scenes[0].repulsion)
    for i in range(16):
        ref = AnalyticNavPolicy(env.layout, scenes[i].repulsion, float(k_a[i]), 1.0).velocity(obs[i])
        np.testing.assert_allclose(fast[i], ref, rtol=1e-12, atol=1e-12)


def test_gains_follow_the_policy_and_the_auditor() -> None:
    paper = paper_suite()
    fig1, gap = paper[0], paper[2]
    assert nav_gain(parse_policy("analytic:paper"), fig1) == pytest.approx(scene_gain(paper_fig1(), "paper"))
    wanted = scene_gain(gap_trap(), "paper", 3.0)
    assert nav_gain(parse_policy("analytic:paper=3"), gap) == pytest.approx(wanted)
    assert nav_gain(parse_policy("analytic:k=0.3"), gap) == 0.3
    from rantzer_envs.audit import safe_gain

    for scene in (paper_fig1(), gap_trap()):
        assert policy_safe_gain(scene, safe_gain(scene), 0.1) == pytest.approx(safe_policy_gain(scene, 0.1))


def test_scene_key_ignores_start_and_name_only() -> None:
    a = paper_fig1()
    assert scene_key(a) == scene_key(a.with_start((1.0, -3.0)))
    assert scene_key(a) != scene_key(gap_trap())
