"""The ``trap`` suite: every generated episode certified again by the auditor, and analytic:paper trapped on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rantzer_envs.audit import audit_scene, default_gain
from rantzer_envs.audit.critical import find_critical_points
from rantzer_envs.audit.flows import navigation_flow
from rantzer_envs.bench.rollout import Job, RunSettings, run_job
from rantzer_envs.bench.specs import parse_policy
from rantzer_envs.bench.suites import SUITES, Episode, SuiteContext, build_suite
from rantzer_envs.bench.trap import MINIMUM_TOLERANCE, trap_episode
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.seeding import evaluation_seed

#: Episodes generated here (the default suite has 50; each certification costs about a second).
EPISODES = 5


@pytest.fixture(scope="module")
def suite() -> tuple[Episode, ...]:
    return build_suite("nav", "trap", SuiteContext(episodes=EPISODES, workers=2))


@pytest.mark.slow
def test_every_episode_is_certified_by_the_auditor(suite: tuple[Episode, ...]) -> None:
    """For every generated episode, independently of the generator: at the paper gain the auditor finds a
    spurious minimum, the auditor's flow from the start ends in it, and a finite safe gain exists above which
    the auditor finds no spurious minimum."""
    assert [e.episode for e in suite] == list(range(EPISODES))
    assert [e.seed for e in suite] == [evaluation_seed(0, k) for k in range(EPISODES)]
    for e in suite:
        scene = e.scene
        assert scene.start is not None and e.env_scene == scene and e.suite == "trap"
        k_p = default_gain(scene)
        report = audit_scene(scene, gain=k_p)
        minima = [np.asarray(c.q) for c in report.critical_points if c.spurious_minimum]
        assert report.spurious_minima >= 1, report.verdict
        flow = navigation_flow(scene, k_p, np.array([scene.start]), dt=0.2, max_steps=3000)
        assert int(flow.outcome[0]) == FlowOutcome.STALLED
        assert min(float(np.linalg.norm(q - flow.final[0])) for q in minima) <= MINIMUM_TOLERANCE
        assert math.isfinite(report.safe_gain) and report.safe_gain > k_p
        assert e.safe_gain == pytest.approx(report.safe_gain, rel=1e-9)
        above = find_critical_points(scene, 1.1 * report.safe_gain)
        assert not any(c.spurious_minimum for c in above)
        # the random-suite sizes: radii, arena, at most 8 obstacles (RantzerNav-v0 takes it), start outside zones
        spec = RandomScenes()
        assert len(scene.obstacles) <= spec.num_obstacles
        assert scene.arena == spec.arena and scene.repulsion == spec.repulsion
        assert all(spec.radius_range[0] <= r <= spec.radius_range[1] for r in scene.radii)
        assert np.all(scene.betas(scene.start) >= scene.repulsion.d)


def test_analytic_paper_is_trapped_on_every_episode(suite: tuple[Episode, ...]) -> None:
    """0% success for analytic:paper on both env versions; the safe gain (rescaled flow) reaches every goal."""
    for version in (1, 0):
        paper = run_job(Job(parse_policy("analytic:paper"), suite, RunSettings(), env_version=version))
        assert [r.outcome for r in paper.results] == ["stalled"] * EPISODES
    safe = run_job(Job(parse_policy("analytic:safe"), suite, RunSettings(), env_version=1))
    assert [r.outcome for r in safe.results] == ["success"] * EPISODES


def test_episodes_depend_on_their_seed_alone(suite: tuple[Episode, ...]) -> None:
    k = EPISODES - 1
    assert trap_episode(k, evaluation_seed(0, k)) == suite[k]  # the parallel build is the sequential one
    other = build_suite("nav", "trap", SuiteContext(seed=7, episodes=1))
    assert other[0].seed == evaluation_seed(7, 0) and other[0].scene != suite[0].scene


def test_trap_is_a_default_suite_with_its_own_count() -> None:
    nav_defaults = [name for (env, name), s in SUITES.items() if env == "nav" and s.default]
    assert nav_defaults == ["paper", "random", "trap"]
    assert SUITES[("nav", "trap")].episodes == 50 and SUITES[("nav", "trap")].env_versions == (0, 1)
