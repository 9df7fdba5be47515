"""Auditing by clusters: far-apart clusters trap at their own gains, the map's safe gain is the largest;
per-cluster results in the report and its JSON; the optional progress bar."""

from __future__ import annotations

import io
import json
import sys

import numpy as np
import pytest

from rantzer_envs.audit import audit_scene, safe_gain
from rantzer_envs.audit import progress as progress_mod
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.audit.progress import AuditProgress
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, Obstacle

PROFILE = RepulsiveProfile(k_r=0.01, c=0.3, d=1.0)


def pair(x: float, radius: float) -> tuple[Obstacle, Obstacle]:
    """Two discs at ``(x, +-0.6)``: a gap facing the goal at the origin's side."""
    return Obstacle((x, -0.6), radius), Obstacle((x, 0.6), radius)


def scene_of(*obstacles: Obstacle) -> NavScene:
    return NavScene(goal=(0.0, 0.0), repulsion=PROFILE, obstacles=obstacles, arena=((-25.0, -5.0), (25.0, 5.0)))


NARROW = pair(-12.0, 0.585)  # gap 0.03
WIDE = pair(12.0, 0.55)  # gap 0.1


def test_two_far_apart_clusters_trap_at_different_gains():
    both = scene_of(*NARROW, *WIDE)
    geo = AuditGeometry.of(both)
    assert geo.num_clusters == 2 and list(geo.labels) == [0, 0, 1, 1]
    narrow, wide = safe_gain(scene_of(*NARROW)), safe_gain(scene_of(*WIDE))
    assert narrow > 5 * wide > 0  # different gains ...
    assert safe_gain(both) == pytest.approx(max(narrow, wide), rel=1e-6)  # ... the map's is the larger one
    # between the two gains only the narrow gap traps, and the report says which cluster it is
    k = np.sqrt(narrow * wide)
    report = audit_scene(both, gain=k, basins=150, seed=1)
    assert report.safe_gain == pytest.approx(narrow, rel=1e-6)
    by_cluster = {c.cluster: c for c in report.clusters}
    assert by_cluster[0].obstacles == (0, 1) and by_cluster[1].obstacles == (2, 3)
    assert by_cluster[0].safe_gain == pytest.approx(narrow, rel=1e-6)
    assert by_cluster[1].safe_gain == pytest.approx(wide, rel=1e-6)
    assert by_cluster[0].traps and not by_cluster[1].traps
    assert report.spurious_minima == by_cluster[0].spurious_minima >= 1
    trap = next(p for p in report.critical_points if p.spurious_minimum)
    assert trap.q[0] < -12.0  # behind the narrow gap, away from the goal
    assert by_cluster[0].trapped_starts == int(report.basins.trapped.sum()) > 0
    assert by_cluster[1].trapped_starts == 0
    data = json.loads(report.to_json())
    assert [c["traps"] for c in data["clusters"]] == [True, False]
    assert set(data["clusters"][0]) == {
        "cluster",
        "obstacles",
        "safe_gain",
        "spurious_minima",
        "traps",
        "trapped_starts",
    }
    # above the larger gain neither traps
    above = audit_scene(both, gain=1.02 * narrow)
    assert above.spurious_minima == 0 and not any(c.traps for c in above.clusters)


def test_progress_bar_is_optional(monkeypatch):
    stream = io.StringIO()
    monkeypatch.setattr(progress_mod, "DELAY", 0.0)
    bar = AuditProgress(["a", "b"], enabled=True, stream=stream)
    assert bar.active
    bar.advance()
    bar.advance()
    bar.close()
    assert "audit: a" in stream.getvalue()
    silent = io.StringIO()
    off = AuditProgress(["a"], enabled=False, stream=silent)
    off.advance()
    off.close()
    assert not off.active and silent.getvalue() == ""
    monkeypatch.setitem(sys.modules, "tqdm", None)  # a plain install without the train extra
    missing = AuditProgress(["a"], enabled=True, stream=silent)
    missing.advance()
    missing.close()
    assert not missing.active and silent.getvalue() == ""
