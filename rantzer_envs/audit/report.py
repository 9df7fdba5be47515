"""The audit of a navigation scene: a typed result, its JSON form and the function that computes it."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from rantzer_envs.audit.basins import BasinEstimate, check_seed, estimate_basins
from rantzer_envs.audit.clusters import ClusterResult, cluster_results
from rantzer_envs.audit.critical import CriticalPoint, find_critical_points
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.audit.progress import AuditProgress
from rantzer_envs.audit.spectrum import trap_spectrum, zones_disjoint
from rantzer_envs.audit.trace import trace_minimum
from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_single, m1
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.validation import as_int, as_real


@dataclass(frozen=True)
class AuditReport:
    """Everything the auditor says about one scene at one gain.

    Attributes
    ----------
    scene : str
        Scene name.
    m1, paper_bound : float
        ``m1`` and bound (6) ``M m1`` (docs/theory.md, "The gain bounds").
    gain : float
        The audited ``k_a``.
    trace_min : float
        Minimum of ``trace Hess phi`` over free space in the arena at ``gain``.
    zones_disjoint : bool
        The certificate of docs/theory.md, "What is true" (then ``safe_gain == 0``).
    safe_gain : float
        ``sup T``: for every larger gain ``q*`` is the only local minimum.
    critical_points : tuple of CriticalPoint
    basins : BasinEstimate or None
        Present when starts were integrated.
    clusters : tuple of ClusterResult
        The clusters of two or more obstacles with overlapping zones: each one's safe gain, its spurious
        minima at ``gain`` and (with basins) its trapped starts.
    """

    scene: str
    m1: float
    paper_bound: float
    gain: float
    trace_min: float
    zones_disjoint: bool
    safe_gain: float
    critical_points: tuple[CriticalPoint, ...]
    basins: BasinEstimate | None = None
    clusters: tuple[ClusterResult, ...] = ()

    @property
    def trace_condition_holds(self) -> bool:
        """``trace Hess phi > 0`` on free space (the paper's condition, which rules out maxima only)."""
        return self.trace_min > 0

    @property
    def spurious_minima(self) -> int:
        """Number of local minima other than ``q*``."""
        return sum(c.spurious_minimum for c in self.critical_points)

    @property
    def verdict(self) -> str:
        """One line: safe or trapped, and why."""
        bound = "satisfies" if self.gain > self.paper_bound else "violates"
        if self.spurious_minima:
            head = (
                f"TRAPPED: {self.spurious_minima} spurious minim{'um' if self.spurious_minima == 1 else 'a'} "
                f"at k_a={self.gain:.6g} (safe gain {self.safe_gain:.6g}); the gain {bound} bound (6) M*m1="
                f"{self.paper_bound:.6g}"
            )
        elif self.gain > self.safe_gain:
            why = "disjoint zones certificate" if self.zones_disjoint else f"k_a > safe gain {self.safe_gain:.6g}"
            head = f"SAFE: q* is the only local minimum at k_a={self.gain:.6g} ({why})"
        else:
            head = (
                f"SAFE AT THIS GAIN: no spurious minimum at k_a={self.gain:.6g}, but gains up to "
                f"{self.safe_gain:.6g} can trap"
            )
        if self.basins is not None:
            lo, hi = self.basins.ci
            head += f"; trapped fraction {self.basins.fraction:.4f} [{lo:.4f}, {hi:.4f}] of {self.basins.samples}"
        return head

    def to_dict(self) -> dict[str, Any]:
        """The JSON mapping (basin keys only with basins; ``clusters``: the per-cluster results)."""
        out: dict[str, Any] = {
            "scene": self.scene,
            "m1": self.m1,
            "paper_bound": self.paper_bound,
            "gain": self.gain,
            "trace_min": self.trace_min,
            "trace_condition_holds": self.trace_condition_holds,
            "zones_disjoint": self.zones_disjoint,
            "safe_gain": self.safe_gain,
            "critical_points": [
                {
                    "q": list(c.q),
                    "kind": c.kind,
                    "eigenvalues": list(c.eigenvalues),
                    "phi": c.phi,
                    "is_goal": c.is_goal,
                }
                for c in self.critical_points
            ],
            "spurious_minima": self.spurious_minima,
            "clusters": [c.to_dict() for c in self.clusters],
        }
        if self.basins is not None:
            out.update(
                trapped_fraction=self.basins.fraction,
                trapped_ci=list(self.basins.ci),
                samples=self.basins.samples,
                stalled=self.basins.stalled,
                unfinished=self.basins.unfinished,
            )
        out["verdict"] = self.verdict
        return out

    def to_json(self, indent: int | None = 2) -> str:
        """``to_dict`` as JSON text."""
        return json.dumps(self.to_dict(), indent=indent)


def _check_gain(gain: object) -> float:
    return as_real(gain, "gain", minimum=0.0, strict=True)


def default_gain(scene: NavScene) -> float:
    """``PAPER_GAIN_FACTOR x M m1`` (the gain-bounded controller just above bound (6)); 1.0 without obstacles."""
    bound = gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)
    return PAPER_GAIN_FACTOR * bound if bound > 0 else 1.0


def audit_scene(
    scene: NavScene,
    gain: float | None = None,
    basins: int = 0,
    seed: int = 0,
    *,
    progress: bool = False,
    clustered: bool = True,
) -> AuditReport:
    """Audit ``scene`` at ``gain`` (default :func:`default_gain`: ``PAPER_GAIN_FACTOR x M m1``).

    Parameters
    ----------
    scene : NavScene
    gain : float, optional
        ``k_a > 0``.
    basins : int
        Number of uniform free starts to integrate (0: none).
    seed : int
        Seed of the starts.
    progress : bool
        Show a progress bar on stderr once the audit runs longer than a second (needs tqdm).
    clustered : bool
        Evaluate each point with the obstacles whose zones reach it (default); ``False`` evaluates every
        point with every obstacle (the reference computation, same answers, slower on maps).
    """
    if not isinstance(scene, NavScene):
        raise ValueError(f"scene={scene!r}: must be a NavScene")
    k_a = default_gain(scene) if gain is None else _check_gain(gain)
    basins = as_int(basins, "basins", minimum=0)
    check_seed(seed)
    phases = ["index", "trace", "safe gain", "critical points"] + (["basins"] if basins else [])
    bar = AuditProgress(phases, enabled=progress)
    try:
        geo = AuditGeometry.of(scene, clustered=clustered)
        geo.prefetch((k_a,))
        bar.advance()
        trace_min, _where = trace_minimum(scene, k_a, field=geo.field if clustered else None)
        bar.advance()
        disjoint = zones_disjoint(scene)
        spectrum = None if disjoint else trap_spectrum(scene, geometry=geo)
        sup = 0.0 if spectrum is None else spectrum.sup
        bar.advance()
        points = tuple(find_critical_points(scene, k_a, geometry=geo))
        bar.advance()
        est = estimate_basins(scene, k_a, basins, seed, field=geo.field, critical=points) if basins else None
        bar.advance()
    finally:
        bar.close()
    cluster_sup = spectrum.cluster_sup(geo.num_clusters) if spectrum is not None else np.zeros(geo.num_clusters)
    trapped = est.finals[est.trapped] if est is not None else None
    return AuditReport(
        scene=scene.name,
        m1=m1(scene.repulsion, scene.radii, scene.robot_radius),
        paper_bound=gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius),
        gain=k_a,
        trace_min=trace_min,
        zones_disjoint=disjoint,
        safe_gain=sup,
        critical_points=points,
        basins=est,
        clusters=cluster_results(geo, cluster_sup, points, trapped),
    )
