"""The ``dense`` and ``forest`` suites, per-suite counts and budgets, and policies on versions a suite refuses."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from rantzer_envs.bench import BenchConfig
from rantzer_envs.bench.plan import build_plan
from rantzer_envs.bench.rollout import Job, RunSettings, run_job
from rantzer_envs.bench.specs import parse_policy
from rantzer_envs.bench.suites import (
    DENSE_NARROW_GAP_PROB,
    DENSE_OBSTACLES,
    FOREST_MAX_STEPS,
    FOREST_MIN_DISTANCE,
    SUITES,
    SuiteContext,
    build_suite,
    dense_env_args,
    random_suite,
)
from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import forest


def _narrow_gaps(scene: NavScene, widest: float) -> int:
    c, r = scene.centers, scene.radii
    return sum(
        float(np.linalg.norm(c[i] - c[j])) - r[i] - r[j] <= widest for i, j in itertools.combinations(range(len(r)), 2)
    )


def test_dense_is_the_envs_own_denser_scenes() -> None:
    suite = build_suite("nav", "dense", SuiteContext(episodes=12))
    ((key, spec),) = dense_env_args()
    assert key == "random_scenes" and spec == dataclasses.replace(
        RandomScenes(), num_obstacles=DENSE_OBSTACLES, narrow_gap_prob=DENSE_NARROW_GAP_PROB
    )
    env = RantzerNavVectorEnv(num_envs=12, random_scenes=spec, version=1)
    env.reset(seed=[e.seed for e in suite])
    for i, e in enumerate(suite):
        assert e.env_scene is None and e.env_args == dense_env_args()
        assert env.scene_at(i).with_start(None) == e.scene.with_start(None)
        np.testing.assert_allclose(env.positions[i], e.scene.start)
        assert len(e.scene.obstacles) == DENSE_OBSTACLES and e.scene.arena == RandomScenes().arena
    widest = RandomScenes().narrow_gap_range[1]
    dense = np.mean([_narrow_gaps(e.scene, widest) for e in suite])
    sparse = np.mean([_narrow_gaps(e.scene, widest) for e in random_suite(12)])
    assert dense >= 3 * sparse and dense >= 8, (dense, sparse)
    # the env draws them on both paths of the runner alike
    spec_ = parse_policy("analytic:paper")
    batched = run_job(Job(spec_, suite[:6], RunSettings(), batched=True))
    single = run_job(Job(spec_, suite[:6], RunSettings(), batched=False))
    assert [(r.outcome, r.steps) for r in batched.results] == [(r.outcome, r.steps) for r in single.results]


def test_forest_goals_and_starts_are_free_and_far_apart() -> None:
    suite = build_suite("nav", "forest", SuiteContext(episodes=7))
    base = forest()
    assert build_suite("nav", "forest", SuiteContext(episodes=7)) == suite
    goals = {e.scene.goal for e in suite}
    assert len(goals) == 2  # groups of five episodes share a goal (one audit per goal for analytic:safe)
    for e in suite:
        scene = e.scene
        assert scene.obstacles is base.obstacles and scene.arena == base.arena and e.env_scene == scene
        assert math.dist(scene.start, scene.goal) >= FOREST_MIN_DISTANCE
        for p in (scene.start, scene.goal):
            assert np.all(scene.betas(p) >= scene.repulsion.d)
    assert len({e.scene.start for e in suite}) == 7


@pytest.mark.slow
def test_analytic_paper_reaches_forest_goals_within_the_budget() -> None:
    suite = build_suite("nav", "forest", SuiteContext(episodes=3))
    out = run_job(Job(parse_policy("analytic:paper"), suite, RunSettings(max_steps=FOREST_MAX_STEPS)))
    assert [r.outcome for r in out.results] == ["success"] * 3
    assert max(r.steps for r in out.results) < FOREST_MAX_STEPS / 2


def test_counts_budgets_and_versions_per_suite() -> None:
    counts = {name: s.episodes for (env, name), s in SUITES.items() if env == "nav"}
    assert counts == {"paper": None, "random": 200, "trap": 50, "dense": 100, "forest": 20}
    assert SuiteContext().count(100) == 100 and SuiteContext(episodes=7).count(100) == 7
    plan = build_plan(BenchConfig(suites=["paper", "forest"], episodes=1, policies=["zero"], workers=1))
    assert plan.suite_settings("forest").max_steps == FOREST_MAX_STEPS
    assert plan.suite_settings("paper").max_steps == 1000
    assert [j.settings.max_steps for j in plan.jobs(plan.policies, record=False)] == [1000, FOREST_MAX_STEPS]
    given = build_plan(BenchConfig(suites=["forest"], episodes=1, max_steps=500, policies=["zero"], workers=1))
    assert given.suite_settings("forest").max_steps == 500
    # RantzerNav-v0 observes at most K = 8 obstacles: its policies skip dense and forest, with a note
    v0 = build_plan(BenchConfig(suites=["paper", "dense"], episodes=2, env_version=0, policies=["zero"], workers=1))
    assert [j.episodes[0].suite for j in v0.jobs(v0.policies, record=False)] == ["paper"]
    assert any("skips that suite" in n and "'dense'" in n for n in v0.notes)
