"""Per-cluster results of an audit: which cluster of overlapping zones traps, and up to which gain.

A cluster is a connected component of the graph "the repulsion zones of obstacles ``i`` and ``j``
intersect". Outside every zone ``phi`` is the attraction alone, whose only critical point is ``q*``, and
on the zones of one cluster ``phi`` is the attraction plus that cluster's repulsion only, so every
critical point other than ``q*`` belongs to exactly one cluster, and the map's safe gain is the largest
of the clusters' (docs/theory.md, "Auditing by clusters").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rantzer_envs.audit.critical import CriticalPoint
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.core.profile import FloatArray


@dataclass(frozen=True)
class ClusterResult:
    """One cluster of two or more obstacles with overlapping zones.

    Attributes
    ----------
    cluster : int
        Cluster number (clusters are numbered by their smallest obstacle index).
    obstacles : tuple of int
        Its obstacles.
    safe_gain : float
        ``sup T`` of the cluster: above it the cluster holds no spurious minimum.
    spurious_minima : int
        Spurious minima in its zones at the audited gain.
    trapped_starts : int or None
        Basin starts that ended in its zones without reaching the goal (None without basins).
    """

    cluster: int
    obstacles: tuple[int, ...]
    safe_gain: float
    spurious_minima: int
    trapped_starts: int | None = None

    @property
    def traps(self) -> bool:
        """The cluster holds a spurious minimum at the audited gain."""
        return self.spurious_minima > 0

    def to_dict(self) -> dict[str, Any]:
        """The JSON mapping of one cluster."""
        out: dict[str, Any] = {
            "cluster": self.cluster,
            "obstacles": list(self.obstacles),
            "safe_gain": self.safe_gain,
            "spurious_minima": self.spurious_minima,
            "traps": self.traps,
        }
        if self.trapped_starts is not None:
            out["trapped_starts"] = self.trapped_starts
        return out


def cluster_results(
    geo: AuditGeometry,
    cluster_sup: FloatArray,
    points: tuple[CriticalPoint, ...],
    trapped_finals: FloatArray | None = None,
) -> tuple[ClusterResult, ...]:
    """The clusters of two or more obstacles of ``geo`` with their sups ``(C,)``, spurious minima among
    ``points`` and (optionally) trapped basin starts by final point ``(n, 2)``."""
    sizes = np.bincount(geo.labels, minlength=geo.num_clusters)
    minima = np.array([p.q for p in points if p.spurious_minimum]).reshape(-1, 2)
    per_min = np.bincount(geo.cluster_of(minima)[geo.cluster_of(minima) >= 0], minlength=geo.num_clusters)
    trapped = None
    if trapped_finals is not None:
        where = geo.cluster_of(trapped_finals)
        trapped = np.bincount(where[where >= 0], minlength=geo.num_clusters)
    out = []
    for c in np.flatnonzero(sizes >= 2):
        out.append(
            ClusterResult(
                cluster=int(c),
                obstacles=tuple(int(o) for o in np.flatnonzero(geo.labels == c)),
                safe_gain=float(cluster_sup[c]),
                spurious_minima=int(per_min[c]),
                trapped_starts=None if trapped is None else int(trapped[c]),
            )
        )
    return tuple(out)
