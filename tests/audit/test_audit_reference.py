"""Same answers: the clustered auditor against the auditor before clusters, and against its own
whole-scene computation (every point evaluated with every obstacle)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rantzer_envs.audit import safe_gain
from rantzer_envs.audit.basins import estimate_basins
from rantzer_envs.audit.critical import find_critical_points
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.core.flow import FlowOutcome
from tests.audit.reference_scenes import scenes

REFERENCE = json.loads((Path(__file__).parent / "data" / "unclustered_reference.json").read_text(encoding="utf-8"))
SCENES = scenes()


def same_points(expected: list[dict], found: list) -> None:
    assert len(found) == len(expected)
    exp = sorted(expected, key=lambda p: tuple(p["q"]))
    got = sorted(found, key=lambda p: p.q)
    for e, g in zip(exp, got):
        np.testing.assert_allclose(g.q, e["q"], rtol=0, atol=1e-9)
        assert g.kind == e["kind"] and g.is_goal == e["is_goal"]
        np.testing.assert_allclose(g.eigenvalues, e["eig"], rtol=1e-7, atol=1e-12)


@pytest.mark.parametrize("name", sorted(REFERENCE["scenes"]))
def test_same_safe_gain_and_critical_points_as_before_clusters(name):
    scene, ref = SCENES[name], REFERENCE["scenes"][name]
    value = safe_gain(scene)
    assert value == pytest.approx(ref["safe_gain"], rel=1e-6, abs=0.0)
    geo = AuditGeometry.of(scene)
    for gain, points in ref["critical"].items():
        found = find_critical_points(scene, float(gain), geometry=geo)
        same_points(points, found)
        spurious = sum(p["kind"] == "minimum" and not p["is_goal"] for p in points)
        assert sum(p.spurious_minimum for p in found) == spurious


@pytest.mark.parametrize("name", sorted(REFERENCE["basins"]))
def test_same_basins_as_before_clusters(name):
    ref = REFERENCE["basins"][name]
    est = estimate_basins(SCENES[name], ref["gain"], ref["samples"], seed=0)
    outcome = np.asarray(ref["outcome"])
    # each start's flow is evaluated with the same terms (minus exact zeros): at most a start that
    # stalls next to a saddle can tip the other way
    assert np.sum(est.outcome != outcome) <= max(1, ref["samples"] // 500)
    trapped_ref = int(np.sum(outcome != FlowOutcome.CONVERGED))
    assert abs(int(est.trapped.sum()) - trapped_ref) <= max(1, ref["samples"] // 500)


@pytest.mark.parametrize("name", ["gap-trap", "paper-fig1-narrow", "random1", "random5"])
def test_clustered_equals_whole_scene_computation(name):
    scene = SCENES[name]
    whole = AuditGeometry.of(scene, clustered=False)
    assert whole.field.index is None  # every point with every obstacle
    assert safe_gain(scene) == pytest.approx(safe_gain(scene, clustered=False), rel=1e-6, abs=0.0)
    k = 0.05
    local = find_critical_points(scene, k)
    full = find_critical_points(scene, k, geometry=whole)
    same_points(
        [{"q": list(p.q), "kind": p.kind, "is_goal": p.is_goal, "eig": list(p.eigenvalues)} for p in full], local
    )
