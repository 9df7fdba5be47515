"""The trap-gain spectrum ``T`` of THEORY 5 and the exact safe gain ``sup T``.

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
from rantzer_envs.audit.newton import newton_minimize, surface_distance
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene

#: Geometric growth of the graded grid spacing away from a gap.
GROWTH = 1.06


def overlapping_pairs(scene: NavScene) -> list[tuple[int, int]]:
    """Obstacle pairs whose repulsion zones intersect: ``|q_i - q_j| < Z_i + Z_j``, ``Z = sqrt(d + R^2)``."""
    z = scene.zone_radii()
    c = scene.centers
    pairs = []
    for i in range(len(z)):
        for j in range(i + 1, len(z)):
            if float(np.linalg.norm(c[i] - c[j])) < float(z[i] + z[j]):
                pairs.append((i, j))
    return pairs


def zones_disjoint(scene: NavScene) -> bool:
    """THEORY 5's certificate: zones pairwise disjoint and ``q*`` outside every zone."""
    goal_clear = bool(np.all(scene.betas(scene.goal) >= scene.repulsion.d))
    return goal_clear and not overlapping_pairs(scene)


@dataclass(frozen=True)
class AlignmentSample:
    """Points of ``Gamma`` with their gains and definiteness.

    Attributes
    ----------
    points : ndarray, shape (n, 2)
    gains : ndarray, shape (n,)
        ``k(q) > 0``.
    min_eigenvalue : ndarray, shape (n,)
        Smallest eigenvalue of ``2 k(q) I + Hess r_S(q)``; positive where ``q`` is a strict minimum.
    """

    points: FloatArray
    gains: FloatArray
    min_eigenvalue: FloatArray

    @property
    def positive_definite(self) -> np.ndarray:
        """Mask of the points that are strict minima of ``phi_{k(q)}``, shape ``(n,)``."""
        return self.min_eigenvalue > 0

    @staticmethod
    def concat(parts: list[AlignmentSample]) -> AlignmentSample:
        """Stack samples."""
        if not parts:
            return AlignmentSample(np.zeros((0, 2)), np.zeros(0), np.zeros(0))
        return AlignmentSample(
            np.concatenate([p.points for p in parts]),
            np.concatenate([p.gains for p in parts]),
            np.concatenate([p.min_eigenvalue for p in parts]),
        )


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
    """

    sample: AlignmentSample
    folds: FloatArray
    fold_points: FloatArray

    @property
    def sup(self) -> float:
        """``sup T`` (0.0 when ``T`` is empty)."""
        return float(np.max(self.folds)) if self.folds.size else 0.0


def graded_axis(lo: float, hi: float, center: float, h0: float, hmax: float) -> FloatArray:
    """Sorted nodes covering ``[lo, hi]``: spacing ``h0`` at ``center``, growing by ``GROWTH`` up to ``hmax``."""
    center = min(max(center, lo), hi)
    out = [center]
    for sign, end in ((1.0, hi), (-1.0, lo)):
        x, h = center, h0
        while sign * (end - x) > 0:
            x = x + sign * h
            out.append(min(x, end) if sign > 0 else max(x, end))
            h = min(h * GROWTH, hmax)
    return np.unique(np.array(out))


def _pair_grid(scene: NavScene, i: int, j: int) -> tuple[FloatArray, tuple[int, ...]]:
    """A grid ``(nv, nu, 2)`` over the lens of zones ``i, j``, graded towards their gap, and the
    obstacles whose zones reach it."""
    c, big_r, z = scene.centers, scene.inflated_radii, scene.zone_radii()
    axis = c[j] - c[i]
    dist = float(np.linalg.norm(axis))
    u_hat = axis / dist
    v_hat = np.array([-u_hat[1], u_hat[0]])
    gap = dist - big_r[i] - big_r[j]
    u_lo, u_hi = max(-z[i], dist - z[j]), min(z[i], dist + z[j])
    v_half = float(min(z[i], z[j]))
    scale = float(min(z[i], z[j]))
    h0 = float(np.clip(gap / 8.0, 1e-6 * scale, 0.005 * scale))
    hmax = 0.015 * scale
    u = graded_axis(float(u_lo), float(u_hi), float(big_r[i] + gap / 2.0), h0, hmax)
    v = graded_axis(-v_half, v_half, 0.0, h0, hmax)
    grid = c[i] + u[None, :, None] * u_hat + v[:, None, None] * v_hat
    reach = np.linalg.norm(c[:, None, :] - grid.reshape(-1, 2)[None], axis=-1).min(axis=1) < z
    return grid, tuple(int(m) for m in np.flatnonzero(reach))


def _zone_grid(scene: NavScene, o: int, points_per_axis: int = 300) -> tuple[FloatArray, tuple[int, ...]]:
    """A uniform grid over the bounding box of zone ``o`` (full search, used to cross-check)."""
    c, z = scene.centers[o], float(scene.zone_radii()[o])
    x = np.linspace(c[0] - z, c[0] + z, points_per_axis)
    y = np.linspace(c[1] - z, c[1] + z, points_per_axis)
    grid = np.stack(np.meshgrid(x, y), axis=-1)
    zr = scene.zone_radii()
    reach = np.linalg.norm(scene.centers - c, axis=-1) < zr + z
    return grid, tuple(int(m) for m in np.flatnonzero(reach))


def _sine(field: SceneField, q: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """``sin angle(grad r_S, q - q*)`` and the mask where ``grad r_S`` points against ``q - q*``."""
    g = field.repulsive_gradient(q)
    e = q - field.goal
    cross = g[..., 0] * e[..., 1] - g[..., 1] * e[..., 0]
    norm = np.linalg.norm(g, axis=-1) * np.linalg.norm(e, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(norm > 0, cross / np.where(norm > 0, norm, 1.0), 0.0)
    opposed = (np.einsum("...i,...i->...", g, e) < 0) & (norm > 0)
    return s, opposed


def alignment_points(field: SceneField, grid: FloatArray, region: np.ndarray) -> FloatArray:
    """Points of ``Gamma`` found on a grid ``(ny, nx, 2)`` restricted to ``region`` ``(ny, nx)``.

    Grid nodes where the sine vanishes exactly are kept; every edge with a strict sign change between
    two valid nodes, one of them opposed, is bisected to ``1e-13`` of its length. Roots where
    ``grad r_S`` does not point against ``q - q*`` are removed by the caller.
    """
    valid = region & field.free(grid)
    s = np.zeros(grid.shape[:2])
    opposed = np.zeros(grid.shape[:2], dtype=bool)
    if valid.any():
        s[valid], opposed[valid] = _sine(field, grid[valid])
    found = [grid[valid & opposed & (s == 0)]]
    for a_sl, b_sl in (
        ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
        ((slice(None, -1), slice(None)), (slice(1, None), slice(None))),
    ):
        # one opposed end suffices: across a narrow gap grad r_S turns so fast that the far end of an
        # edge crossing Gamma can already point with q - q*; roots that are not opposed are dropped later
        edge = valid[a_sl] & valid[b_sl] & (s[a_sl] * s[b_sl] < 0) & (opposed[a_sl] | opposed[b_sl])
        if not edge.any():
            continue
        a, b = grid[a_sl][edge], grid[b_sl][edge]
        sa = s[a_sl][edge]
        for _ in range(45):
            mid = 0.5 * (a + b)
            sm, _opp = _sine(field, mid)
            left = np.sign(sm) == np.sign(sa)
            a = np.where(left[:, None], mid, a)
            sa = np.where(left, sm, sa)
            b = np.where(left[:, None], b, mid)
        found.append(0.5 * (a + b))
    return np.concatenate(found).reshape(-1, 2)


def _evaluate(field: SceneField, points: FloatArray) -> AlignmentSample:
    if points.shape[0] == 0:
        return AlignmentSample.concat([])
    _s, opposed = _sine(field, points)
    points = points[opposed & field.free(points)]
    k = field.alignment_gain(points)
    w = np.asarray(np.linalg.eigvalsh(field.hessian(points, k)), dtype=np.float64)
    return AlignmentSample(points, k, w[:, 0])


def sample_alignment_curve(scene: NavScene, *, full: bool = False) -> AlignmentSample:
    """``Gamma`` where two or more zones overlap (``full``: over every zone, a slower cross-check)."""
    parts = []
    z = scene.zone_radii()
    if full:
        regions = [_zone_grid(scene, o) for o in range(len(scene.obstacles))]
    else:
        regions = [_pair_grid(scene, i, j) for i, j in overlapping_pairs(scene)]
    for n, (grid, subset) in enumerate(regions):
        field = SceneField(scene, subset)
        dist = np.linalg.norm(grid[..., None, :] - scene.centers, axis=-1)
        inside = dist < z
        if full:
            region = inside[..., n]
        else:
            i, j = overlapping_pairs(scene)[n]
            region = inside[..., i] & inside[..., j]
        parts.append(_evaluate(field, alignment_points(field, grid, region)))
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
    far = np.linalg.norm(res.q - field.goal, axis=-1) > 1e-6
    keep = res.converged & far & (np.linalg.norm(res.q - q0, axis=-1) <= 0.25 * surface_distance(field, q0))
    q, k = res.q[keep], np.asarray(k0, dtype=np.float64)[keep]
    step = 0.05 * k
    active = np.ones(k.size, dtype=bool)
    for _ in range(max_rounds):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        kt = k[idx] + step[idx]
        r = newton_minimize(field, q[idx], kt, max_iter=60, radius=0.25 * surface_distance(field, q[idx]))
        ok = r.converged & (np.linalg.norm(r.q - field.goal, axis=-1) > 1e-6)
        k[idx[ok]], q[idx[ok]] = kt[ok], r.q[ok]
        step[idx[ok]] = np.minimum(2.0 * step[idx[ok]], k[idx[ok]])
        step[idx[~ok]] *= 0.5
        active = step > rtol * k
    return k, q


def trap_spectrum(scene: NavScene, *, full: bool = False) -> Spectrum:
    """Sample ``Gamma``, then follow representative strict minima to their folds."""
    sample = sample_alignment_curve(scene, full=full)
    field = SceneField(scene)
    pd = sample.positive_definite
    if not pd.any():
        return Spectrum(sample, np.zeros(0), np.zeros((0, 2)))
    seeds = _representatives(sample)
    seed_gain = field.alignment_gain(seeds)
    folds, points = follow_to_fold(field, seeds, seed_gain)
    return Spectrum(sample, folds, points)


def safe_gain(scene: NavScene) -> float:
    """``sup T``: above this gain ``q*`` is the only local minimum (0.0 when ``T`` is empty).

    Scenes with the disjoint-zones certificate return 0.0 exactly (THEORY 5's theorem).
    """
    if not isinstance(scene, NavScene):
        raise ValueError(f"scene={scene!r}: must be a NavScene (use rantzer_envs.scenes.nav_scene for names/files)")
    if zones_disjoint(scene):
        return 0.0
    return trap_spectrum(scene).sup
