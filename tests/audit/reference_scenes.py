"""The scenes the auditor's tests use, and how ``data/unclustered_reference.json`` was captured.

The reference holds the answers of the auditor before it audited by clusters (commit ``100be6d``, every
point evaluated with every obstacle): the safe gain of each scene, the critical points at the gains
the tests use, and the outcome of seeded basin estimates. To capture it again from that commit::

    git worktree add /tmp/ref 100be6d && cd /tmp/ref && python /path/to/tests/audit/reference_scenes.py OUT.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, Obstacle, gap_trap, paper_fig1, paper_fig1_narrow
from rantzer_envs.scenes.io import nav_scene_from_dict

#: The random scenes of the reference (``random_scene`` of seeds 0-12, disjoint zones of seeds 11 and 4) as the
#: preset drew them when the reference was captured.
RANDOM_SCENES = Path(__file__).with_name("data") / "random_reference_scenes.json"
TWO_DISCS = [(0.6, 0.5999, 2.0, 0.0), (0.6, 0.55, 2.0, 0.0), (0.6, 0.45, 2.0, 0.0), (1.0, 0.98, 2.5, 0.1)]


def two_discs(a: float, radius: float, depth: float, robot_radius: float = 0.0) -> NavScene:
    """Discs at ``(+-a, 0)``, goal ``(0, -depth)`` (as in ``test_audit_spectrum.py``)."""
    return NavScene(
        goal=(0.0, -depth),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle((-a, 0.0), radius - robot_radius), Obstacle((a, 0.0), radius - robot_radius)),
        robot_radius=robot_radius,
        arena=((-3.0, -depth - 1.0), (3.0, 3.0)),
    )


def asymmetric() -> NavScene:
    """The asymmetric pair of ``test_audit_spectrum.py``."""
    return NavScene(
        goal=(0.5, -2.2),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle((-0.6, 0.0), 0.58), Obstacle((0.65, 0.1), 0.62)),
        arena=((-3.0, -3.0), (3.0, 3.0)),
    )


def bound(scene: NavScene) -> float:
    """``M m1``."""
    return gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)


def scenes() -> dict[str, NavScene]:
    """Every scene of the audit tests, by reference name."""
    out = {"gap-trap": gap_trap(), "paper-fig1": paper_fig1(), "paper-fig1-narrow": paper_fig1_narrow()}
    out["asym"] = asymmetric()
    for p in TWO_DISCS:
        out["two_discs" + repr(p)] = two_discs(*p)
    # the random scenes of the reference, as drawn when it was captured (the preset's sampler has changed since)
    stored = json.loads(RANDOM_SCENES.read_text(encoding="utf-8"))
    out.update({name: nav_scene_from_dict(data) for name, data in stored.items()})
    return out


def critical_gains(all_scenes: dict[str, NavScene]) -> dict[str, list[float]]:
    """The gains at which critical points were captured (besides ``0.999`` and ``1.01`` x the safe gain
    of random seeds 0 to 2)."""
    gap, narrow = all_scenes["gap-trap"], all_scenes["paper-fig1-narrow"]
    out = {
        "gap-trap": [0.14, 1.4, 14.0, 2 * bound(gap), 10 * bound(gap)],
        "paper-fig1": [0.02, 0.2],
        "paper-fig1-narrow": [0.51, 10 * bound(narrow)],
        "disjoint11": [1.1 * bound(all_scenes["disjoint11"])],
    }
    for seed in range(6):
        out[f"random{seed}"] = [0.05, 0.3, 1.0]
    return out


BASINS = [("gap-trap", "2 M m1", 2000), ("paper-fig1", 0.02, 1000), ("random0", "2 M m1", 1000)]


def basin_gain(scene: NavScene, gain: float | str) -> float:
    """``gain``, or ``2 M m1``."""
    return 2 * bound(scene) if gain == "2 M m1" else float(gain)


def capture() -> dict[str, object]:
    """The answers of the auditor in this tree (run at the reference commit to capture the reference)."""
    from rantzer_envs.audit import safe_gain
    from rantzer_envs.audit.basins import estimate_basins
    from rantzer_envs.audit.critical import find_critical_points

    all_scenes = scenes()
    gains = critical_gains(all_scenes)
    out: dict[str, object] = {}
    for name, scene in all_scenes.items():
        sg = safe_gain(scene)
        ks = list(gains.get(name, []))
        if name in ("random0", "random1", "random2"):
            ks += [0.999 * sg, 1.01 * sg]
        crit = {}
        for k in ks:
            pts = find_critical_points(scene, k)
            crit[repr(k)] = [
                {"q": list(p.q), "kind": p.kind, "is_goal": p.is_goal, "eig": list(p.eigenvalues), "phi": p.phi}
                for p in pts
            ]
        out[name] = {"safe_gain": sg, "critical": crit}
    basins = {}
    for name, gain, n in BASINS:
        scene = all_scenes[name]
        k = basin_gain(scene, gain)
        est = estimate_basins(scene, k, n, seed=0)
        basins[name] = {"gain": k, "samples": n, "fraction": est.fraction, "outcome": est.outcome.tolist()}
    return {"scenes": out, "basins": basins}


if __name__ == "__main__":
    with open(sys.argv[1], "w", encoding="utf-8") as fh:
        json.dump(capture(), fh)
