"""audit_scene, the report's JSON keys and verdict, and input errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rantzer_envs.audit import audit_scene, default_gain, safe_gain
from rantzer_envs.audit.formation import audit_formation
from rantzer_envs.audit.trace import trace_minimum
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.bounds import gain_bound_formation, gain_bound_single, m1
from rantzer_envs.scenes import gap_trap, paper_fig1, paper_fig2, random_scene

KEYS = {
    "m1",
    "paper_bound",
    "trace_min",
    "trace_condition_holds",
    "zones_disjoint",
    "safe_gain",
    "critical_points",
    "spurious_minima",
    "gain",
    "verdict",
}
BASIN_KEYS = {"trapped_fraction", "trapped_ci", "samples"}


def test_report_keys_and_values_gap_trap():
    scene = gap_trap()
    report = audit_scene(scene, gain=0.3, basins=200, seed=1)
    data = json.loads(report.to_json())
    assert KEYS | BASIN_KEYS <= set(data)
    assert data["m1"] == pytest.approx(m1(scene.repulsion, scene.radii))
    assert data["paper_bound"] == pytest.approx(0.1407, abs=5e-5)  # docs/theory.md, "The gap trap"
    assert data["gain"] == 0.3
    assert data["spurious_minima"] >= 1 and "TRAPPED" in data["verdict"]
    assert data["safe_gain"] == pytest.approx(safe_gain(scene))
    assert data["samples"] == 200 and 0 < data["trapped_fraction"] < 1
    lo, hi = data["trapped_ci"]
    assert lo <= data["trapped_fraction"] <= hi
    for c in data["critical_points"]:
        assert set(c) == {"q", "kind", "eigenvalues", "phi", "is_goal"}
        assert c["kind"] in {"minimum", "saddle", "maximum"}
    assert "\n" not in data["verdict"]


def test_no_basin_keys_without_basins_and_default_gain():
    scene = paper_fig1()
    data = audit_scene(scene).to_dict()
    assert not BASIN_KEYS & set(data)
    assert data["gain"] == pytest.approx(1.1 * gain_bound_single(scene.repulsion, scene.radii))
    assert data["gain"] == pytest.approx(default_gain(scene))


def test_safe_verdict_on_disjoint_scene():
    scene = random_scene(np.random.default_rng(4), disjoint_zones=True)
    report = audit_scene(scene)
    assert report.zones_disjoint and report.safe_gain == 0.0 and report.spurious_minima == 0
    assert report.verdict.startswith("SAFE")


def test_trace_minimum_is_a_minimum():
    scene = gap_trap()
    k_a = 0.5 * gain_bound_single(scene.repulsion, scene.radii)  # below bound (6): trace can be negative
    value, where = trace_minimum(scene, k_a)
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    assert value == pytest.approx(float(ncore.trace_hess_phi(where, k_a, *args)))
    rng = np.random.default_rng(0)
    lo, hi = np.asarray(scene.arena[0]), np.asarray(scene.arena[1])
    q = rng.uniform(lo, hi, size=(20000, 2))
    q = q[np.all(scene.betas(q) > 0, axis=-1)]
    assert value <= np.min(ncore.trace_hess_phi(q, k_a, *args)) + 1e-12
    assert value < 0  # the quintic branch beats the attraction below the bound
    above, _ = trace_minimum(scene, 1.01 * gain_bound_single(scene.repulsion, scene.radii))
    assert above > 0  # bound (6) is exactly what makes the trace positive


@pytest.mark.parametrize("gain", [-1.0, 0.0, float("nan"), float("inf"), True, "1"])
def test_bad_gain(gain):
    with pytest.raises(ValueError, match="gain"):
        audit_scene(gap_trap(), gain=gain)
    with pytest.raises(ValueError, match="gain"):
        audit_formation(paper_fig2(), gain=gain)


@pytest.mark.parametrize("basins", [-1, 1.5, True])
def test_bad_basins(basins):
    with pytest.raises(ValueError, match="basins"):
        audit_scene(gap_trap(), basins=basins)


def test_scene_type_is_checked():
    for fn in (safe_gain, audit_scene):
        with pytest.raises(ValueError, match="NavScene"):
            fn("gap-trap")  # type: ignore[arg-type]


def test_formation_report():
    spec = paper_fig2()
    report = audit_formation(spec, basins=60, seed=2)
    data = report.to_dict()
    assert data["paper_bound"] == pytest.approx(gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees))
    assert data["gain"] == pytest.approx(1.1 * data["paper_bound"])
    assert data["samples"] == 60 and 0 <= data["trapped_fraction"] <= 1
    again = audit_formation(spec, basins=60, seed=2)
    np.testing.assert_array_equal(report.basins.starts, again.basins.starts)
    starts = report.basins.starts
    dist = np.linalg.norm(starts[:, :, None] - starts[:, None], axis=-1) + np.eye(4) * 1e9
    assert np.all(dist > 2 * spec.robot_radius)
