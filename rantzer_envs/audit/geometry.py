"""What one audit of a scene computes once: the field, the overlapping pairs, the clusters and ``Gamma``.

``AuditGeometry.of(scene)`` evaluates with the scene's :func:`zone_index` (a
:class:`~rantzer_envs.scenes.spatial.ZoneIndex`: each point sees only the obstacles whose zones can reach
it); ``AuditGeometry.of(scene, clustered=False)`` evaluates every point with every obstacle of the scene, the
un-clustered computation the tests compare against. The sample of ``Gamma`` does not depend on the gain, so
the safe gain and the critical points at any gain share it. The connected components of the graph "zones
``i`` and ``j`` intersect" are the scene's *clusters* (docs/theory.md, "Auditing by clusters").
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.gamma import AlignmentSample, bisect_scans, evaluate_alignment, scan_edges
from rantzer_envs.audit.lens import CHUNK_NODES, grid_minima_many, grid_tables, grid_terms, pair_grids
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.spatial import ZoneIds as IntArray
from rantzer_envs.scenes.spatial import ZoneIndex, close_pairs

PairGrid = tuple[int, FloatArray, np.ndarray]


def zone_index(scene: NavScene) -> ZoneIndex:
    """The scene's :class:`~rantzer_envs.scenes.spatial.ZoneIndex`, over the box of every zone, the goal, the
    arena and the start."""
    c = np.asarray(scene.centers, dtype=np.float64).reshape(-1, 2)
    z = scene.zone_radii()
    pts = [np.asarray(scene.goal, dtype=np.float64)[None]]
    if c.shape[0]:
        pts += [c - z[:, None], c + z[:, None]]
    if scene.arena is not None:
        pts.append(np.asarray(scene.arena, dtype=np.float64))
    if scene.start is not None:
        pts.append(np.asarray(scene.start, dtype=np.float64)[None])
    allp = np.concatenate(pts)
    return ZoneIndex.build(c, scene.inflated_radii, z, allp.min(axis=0), allp.max(axis=0))


def overlapping_pairs(scene: NavScene) -> list[tuple[int, int]]:
    """Obstacle pairs ``i < j`` whose repulsion zones intersect, ``|q_i - q_j| < Z_i + Z_j``, in
    lexicographic order (the world's grid finds the candidates, :func:`~rantzer_envs.scenes.spatial.close_pairs`:
    about ``O(M)`` for a map)."""
    if len(scene.obstacles) < 2:
        return []
    z = scene.zone_radii()
    c = scene.centers
    cand = close_pairs(c, 2.0 * float(np.max(z)))
    i, j = cand[:, 0], cand[:, 1]
    keep = np.linalg.norm(c[i] - c[j], axis=1) < z[i] + z[j]
    return [(int(a), int(b)) for a, b in zip(i[keep], j[keep])]


def cluster_labels(scene: NavScene, pairs: list[tuple[int, int]] | None = None) -> IntArray:
    """Cluster of each obstacle ``(M,)``: connected components of overlapping zones, numbered in the
    order of their smallest obstacle index."""
    m = len(scene.obstacles)
    if m == 0:
        return np.zeros(0, dtype=np.intp)
    pairs = overlapping_pairs(scene) if pairs is None else pairs
    arr = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    graph = coo_matrix((np.ones(arr.shape[0]), (arr[:, 0], arr[:, 1])), shape=(m, m))
    raw = connected_components(graph, directed=False)[1]
    _, first = np.unique(raw, return_index=True)
    rank = np.empty(first.size, dtype=np.intp)
    rank[np.argsort(first)] = np.arange(first.size)
    return np.asarray(rank[raw], dtype=np.intp)


@dataclass(frozen=True)
class AuditGeometry:
    """The shared, gain-independent part of an audit.

    Attributes
    ----------
    scene : NavScene
    field : SceneField
        Local (indexed) or, with ``clustered=False``, the whole scene at every point.
    pairs : list of (int, int)
        Overlapping zones, ``i < j``, lexicographic.
    labels : ndarray of int, shape (M,)
        Cluster of each obstacle.
    """

    scene: NavScene
    field: SceneField
    pairs: list[tuple[int, int]]
    labels: IntArray
    _cache: dict[str, object] = dataclass_field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def of(cls, scene: NavScene, *, clustered: bool = True) -> AuditGeometry:
        """The geometry of ``scene`` (``clustered``: local evaluation through a zone index)."""
        pairs = overlapping_pairs(scene)
        index = zone_index(scene) if len(scene.obstacles) else None
        scene_field = SceneField(scene, index=index) if clustered and index is not None else SceneField(scene)
        return cls(scene, scene_field, pairs, cluster_labels(scene, pairs))

    @property
    def num_clusters(self) -> int:
        """Number of clusters (an obstacle whose zone meets no other is a cluster of its own)."""
        return int(self.labels.max()) + 1 if self.labels.size else 0

    def pair_batches(self, limit: int = CHUNK_NODES) -> Iterator[list[PairGrid]]:
        """``(pair index, grid, region)`` of every pair, in runs of at most ``limit`` grid nodes."""
        run: list[PairGrid] = []
        total = 0
        for n, (grid, region) in enumerate(pair_grids(self.scene, self.pairs)):
            size = grid.shape[0] * grid.shape[1]
            if run and total + size > limit:
                yield run
                run, total = [], 0
            run.append((n, grid, region))
            total += size
        if run:
            yield run

    def prefetch(self, gains: tuple[float, ...]) -> None:
        """Compute the grid minima of ``|grad phi_k|`` on the lens grids for these gains in the same pass
        over the grids as ``Gamma`` (the nodes' ``grad r_S`` does not depend on the gain)."""
        self._cache["prefetch"] = tuple(float(k) for k in gains)

    def pair_minima(self, k: float) -> list[FloatArray]:
        """Nodes of each lens grid where ``|grad phi_k|^2`` is no larger than at its 8 neighbours."""
        cached = self._cache.get(f"minima {float(k)!r}")
        if cached is not None:
            return list(cached)  # type: ignore[call-overload]
        out: list[FloatArray] = []
        for batch in self.pair_batches():
            grids = [g for _, g, _r in batch]
            tables = grid_tables(self.field, grids)
            terms = None if tables is None else grid_terms(self.field, grids, tables)
            out += grid_minima_many(self.field, grids, k, terms)
        return out

    def gamma(self) -> tuple[AlignmentSample, IntArray]:
        """``Gamma`` over every lens, with the pair each point came from ``(n,)`` (computed once)."""
        cached = self._cache.get("gamma")
        if cached is None:
            parts, owners = [], []
            gains: tuple[float, ...] = self._cache.get("prefetch", ())  # type: ignore[assignment]
            minima: dict[float, list[FloatArray]] = {k: [] for k in gains}
            runs, scans = [], []
            for batch in self.pair_batches():
                grids = [g for _, g, _r in batch]
                nodes = np.concatenate([g.reshape(-1, 2) for g in grids])
                tables = grid_tables(self.field, grids)
                terms = None
                if gains:
                    if tables is None:
                        terms = self.field.free_and_gradient(nodes)
                    else:
                        terms = grid_terms(self.field, grids, tables, nodes)
                    for k in gains:
                        minima[k] += grid_minima_many(self.field, grids, k, terms, nodes)
                scans.append(scan_edges(self.field, [(g, r) for _, g, r in batch], terms, tables, nodes))
                runs.append([n for n, _g, _r in batch])
            # the edges of every lens bisected together: the same roots, the halvings' overhead paid once
            for pairs, scan, roots in zip(runs, scans, bisect_scans(self.field, scans)):
                found = scan.points(roots)
                pair_of = np.concatenate([np.full(p.shape[0], n, dtype=np.intp) for n, p in zip(pairs, found)])
                sample, kept = evaluate_alignment(self.field, np.concatenate(found), return_mask=True)
                parts.append(sample)
                owners.append(pair_of[kept])
            owner = np.concatenate(owners) if owners else np.zeros(0, dtype=np.intp)
            cached = (AlignmentSample.concat(parts), owner)
            self._cache["gamma"] = cached
            for k, found_minima in minima.items():
                self._cache[f"minima {k!r}"] = found_minima
        sample, owner = cached  # type: ignore[misc]
        return sample, owner

    def cluster_of(self, points: FloatArray) -> IntArray:
        """Cluster whose zones hold each point ``(n, 2)``; ``-1`` outside every zone."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.full(pts.shape[0], -1, dtype=np.intp)
        if not len(self.scene.obstacles) or pts.shape[0] == 0:
            return out
        index = self.field.index or zone_index(self.scene)
        rows, valid = index.neighbours(pts)
        safe = np.where(valid, rows, 0)
        beta = np.sum((pts[:, None, :] - index.centers[safe]) ** 2, axis=-1) - index.inflated[safe] ** 2
        inside = valid & (beta < self.scene.repulsion.d)
        # the zones around one point all belong to one cluster (they intersect)
        first = np.argmax(inside, axis=1)
        hit = inside.any(axis=1)
        out[hit] = self.labels[rows[np.flatnonzero(hit), first[hit]]]
        return out
