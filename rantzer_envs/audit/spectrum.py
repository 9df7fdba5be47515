"""The trap-gain spectrum ``T`` and the exact safe gain ``sup T`` (docs/theory.md, "What is true").

Every critical point of ``phi_k = k |q - q*|^2 + r_S`` lies on the alignment curve
``Gamma = {q : grad r_S(q) = -lambda (q - q*), lambda > 0}`` at the gain
``k(q) = -grad r_S(q) . (q - q*) / (2 |q - q*|^2)``, and it is a strict minimum iff
``2 k(q) I + Hess r_S(q)`` is positive definite. So ``T`` is the set of ``k(q)`` over the positive
definite part of ``Gamma``.

A point where only one zone ``{beta_o < d}`` is active is never such a minimum (the tangential
eigenvalue is ``-2 k |q* - q_o| / t < 0``), so the positive definite part lies where two or more
zones overlap. For every overlapping pair we lay a grid graded towards the gap between the two
discs, find ``Gamma`` as the zero set of ``sin angle(grad r_S, q - q*)`` (sign changes on grid edges,
refined by bisection), and evaluate ``k`` and the definiteness at each point. Along ``Gamma`` the
gain is monotone except where ``Hess phi_k`` is singular, so ``sup T`` is attained at a fold: from
representative positive definite points we follow the minimum upwards in ``k`` (batched damped
Newton, step halving) until it disappears. ``sup T`` is the largest fold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.gamma import AlignmentSample, alignment_points_many, evaluate_alignment
from rantzer_envs.audit.geometry import AuditGeometry, overlapping_pairs
from rantzer_envs.audit.lens import chunked, graded_axis, zone_grid
from rantzer_envs.audit.newton import newton_minimize, surface_distance
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.spatial import planar_norm

__all__ = [
    "AlignmentSample",
    "Spectrum",
    "follow_to_fold",
    "graded_axis",
    "overlapping_pairs",
    "safe_gain",
    "sample_alignment_curve",
    "trap_spectrum",
    "zones_disjoint",
]


def zones_disjoint(scene: NavScene) -> bool:
    """The certificate of docs/theory.md, "What is true": zones pairwise disjoint and ``q*`` outside every zone."""
    goal_clear = bool(np.all(scene.betas(scene.goal) >= scene.repulsion.d))
    return goal_clear and not overlapping_pairs(scene)


@dataclass(frozen=True)
class Spectrum:
    """The sampled trap-gain spectrum of a scene.

    Attributes
    ----------
    sample : AlignmentSample
        ``Gamma`` in the searched regions.
    folds : ndarray, shape (F,)
        Gains at which a branch of spurious minima disappears (upper ends of components of ``T``).
    fold_points : ndarray, shape (F, 2)
        The minimum just below each fold.
    fold_clusters : ndarray of int, shape (F,)
        Cluster of each fold point (``AuditGeometry.labels``).
    """

    sample: AlignmentSample
    folds: FloatArray
    fold_points: FloatArray
    fold_clusters: np.ndarray

    @property
    def sup(self) -> float:
        """``sup T`` (0.0 when ``T`` is empty)."""
        return float(np.max(self.folds)) if self.folds.size else 0.0

    def cluster_sup(self, num_clusters: int) -> FloatArray:
        """``sup T`` of each cluster ``(num_clusters,)``: the largest fold among its points (0 if none)."""
        out = np.zeros(num_clusters)
        ok = self.fold_clusters >= 0
        np.maximum.at(out, self.fold_clusters[ok], self.folds[ok])
        return out


def sample_alignment_curve(
    scene: NavScene, *, full: bool = False, geometry: AuditGeometry | None = None
) -> AlignmentSample:
    """``Gamma`` where two or more zones overlap (``full``: over every zone, a slower cross-check)."""
    geo = AuditGeometry.of(scene) if geometry is None else geometry
    if not full:
        return geo.gamma()[0]
    parts = []
    m = len(scene.obstacles)
    for run in chunked([300 * 300] * m):
        grids = [zone_grid(scene, o) for o in run]
        parts += [evaluate_alignment(geo.field, pts) for pts in alignment_points_many(geo.field, grids)]
    return AlignmentSample.concat(parts)


def _representatives(sample: AlignmentSample) -> FloatArray:
    """The highest-gain point of each connected piece of the positive definite part of ``Gamma``.

    ``k`` is monotone along a piece, so following its top point upwards reaches the piece's fold.
    Two sampled points are linked when closer than 2.5 times the larger of their nearest-neighbour
    distances on ``Gamma`` (the local grid spacing).
    """
    pd = sample.positive_definite
    pts, gains = sample.points[pd], sample.gains[pd]
    if pts.shape[0] <= 1:
        return pts
    nn_all = np.asarray(cKDTree(sample.points).query(pts, k=2)[0])[:, 1]
    tree = cKDTree(pts)
    pairs = tree.query_pairs(2.5 * float(np.max(nn_all)), output_type="ndarray")
    if pairs.size:
        link = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
        keep = link <= 2.5 * np.maximum(nn_all[pairs[:, 0]], nn_all[pairs[:, 1]])
        pairs = pairs[keep]
    n = pts.shape[0]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else None
    labels = connected_components(graph, directed=False)[1] if graph is not None else np.arange(n)
    tops = [int(np.flatnonzero(labels == lab)[np.argmax(gains[labels == lab])]) for lab in np.unique(labels)]
    return pts[tops]


def follow_to_fold(
    field: SceneField, q0: FloatArray, k0: FloatArray, *, rtol: float = 1e-6, max_rounds: int = 600
) -> tuple[FloatArray, FloatArray]:
    """Follow strict minima ``q0`` ``(B, 2)`` of ``phi_{k0}`` upwards in ``k`` until each disappears.

    Returns the last gains ``(B',)`` at which each branch still has a minimum (within ``rtol``) and
    the minima there ``(B', 2)``; starts that are not strict minima are dropped.
    """
    res = newton_minimize(field, q0, k0)
    far = planar_norm(res.q - field.goal) > 1e-6
    keep = res.converged & far & (planar_norm(res.q - q0) <= 0.25 * surface_distance(field, q0))
    q, k = res.q[keep], np.asarray(k0, dtype=np.float64)[keep]
    step = 0.05 * k
    active = np.ones(k.size, dtype=bool)
    for _ in range(max_rounds):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        kt = k[idx] + step[idx]
        r = newton_minimize(field, q[idx], kt, max_iter=60, radius=0.25 * surface_distance(field, q[idx]))
        ok = r.converged & (planar_norm(r.q - field.goal) > 1e-6)
        k[idx[ok]], q[idx[ok]] = kt[ok], r.q[ok]
        step[idx[ok]] = np.minimum(2.0 * step[idx[ok]], k[idx[ok]])
        step[idx[~ok]] *= 0.5
        active = step > rtol * k
    return k, q


def trap_spectrum(scene: NavScene, *, full: bool = False, geometry: AuditGeometry | None = None) -> Spectrum:
    """Sample ``Gamma``, then follow representative strict minima to their folds."""
    geo = AuditGeometry.of(scene) if geometry is None else geometry
    sample = sample_alignment_curve(scene, full=full, geometry=geo)
    pd = sample.positive_definite
    if not pd.any():
        return Spectrum(sample, np.zeros(0), np.zeros((0, 2)), np.zeros(0, dtype=np.intp))
    seeds = _representatives(sample)
    seed_gain = geo.field.alignment_gain(seeds)
    folds, points = follow_to_fold(geo.field, seeds, seed_gain)
    return Spectrum(sample, folds, points, geo.cluster_of(points))


def safe_gain(scene: NavScene, *, clustered: bool = True) -> float:
    """``sup T``: above this gain ``q*`` is the only local minimum (0.0 when ``T`` is empty).

    Scenes with the disjoint-zones certificate return 0.0 exactly (docs/theory.md, "What is true").
    ``clustered=False`` evaluates every point with every obstacle (the reference computation).
    """
    if not isinstance(scene, NavScene):
        raise ValueError(f"scene={scene!r}: must be a NavScene (use rantzer_envs.scenes.nav_scene for names/files)")
    if zones_disjoint(scene):
        return 0.0
    return trap_spectrum(scene, geometry=AuditGeometry.of(scene, clustered=clustered)).sup
