"""The bench's batched analytic actor and cached gains equal the policy's and the auditor's own code."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rantzer_envs.bench.actors import make_actor, nav_gain
from rantzer_envs.bench.safe_gains import scene_key
from rantzer_envs.bench.specs import parse_policy
from rantzer_envs.bench.suites import paper_suite, random_suite
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy, scene_gain
from rantzer_envs.scenes import gap_trap, paper_fig1


@pytest.mark.parametrize("integrator", ["flow", "euler"])
def test_batched_actor_is_the_policy_row_by_row(integrator: str) -> None:
    episodes = random_suite(6)
    env = RantzerNavVectorEnv(num_envs=6)
    obs, _ = env.reset(seed=[e.seed for e in episodes])
    rng = np.random.default_rng(3)
    for _ in range(4):  # a few states away from the starts
        obs, *_ = env.step(rng.uniform(-1, 1, (6, 2)).astype(np.float32))
    text = "analytic:paper" if integrator == "flow" else "analytic:paper:euler"
    spec = parse_policy(text)
    assert spec.integrator == integrator
    actions = make_actor(spec, episodes, env=env)(obs)
    for i, e in enumerate(episodes):
        single = AnalyticNavPolicy.for_scene(
            e.scene, env.layout, "paper", v_max=env.config.v_max, dt=env.config.dt, integrator=integrator
        )
        np.testing.assert_allclose(actions[i], single.predict(obs[i])[0], rtol=1e-6, atol=1e-7)


def test_gains_follow_the_policy_and_the_auditor() -> None:
    paper = paper_suite()
    fig1, gap = paper[0], paper[2]
    assert nav_gain(parse_policy("analytic:paper"), fig1) == pytest.approx(scene_gain(paper_fig1(), "paper"))
    wanted = scene_gain(gap_trap(), "paper", 3.0)
    assert nav_gain(parse_policy("analytic:paper=3"), gap) == pytest.approx(wanted)
    assert nav_gain(parse_policy("analytic:k=0.3"), gap) == 0.3
    from rantzer_envs.audit import safe_gain

    for episode in (fig1, gap):  # the cached safe gain gives the gain the policy computes
        cached = dataclasses.replace(episode, safe_gain=safe_gain(episode.scene))
        assert nav_gain(parse_policy("analytic:safe"), cached) == pytest.approx(scene_gain(episode.scene, "safe"))


def test_scene_key_ignores_start_and_name_only() -> None:
    a = paper_fig1()
    assert scene_key(a) == scene_key(a.with_start((1.0, -3.0)))
    assert scene_key(a) != scene_key(gap_trap())
