"""The alignment curve ``Gamma`` found on the lens grids of overlapping zones, batched over all pairs of a scene.

Every critical point of ``phi_k`` lies on ``Gamma = {q : grad r_S(q) = -lambda (q - q*), lambda > 0}``
(docs/theory.md, "What is true"). On the grid of every pair of overlapping zones
(:mod:`rantzer_envs.audit.lens`) ``Gamma`` is found as the zero set of ``sin angle(grad r_S, q - q*)`` by
bisecting the grid edges with a sign change. The edges of many pairs are scanned and bisected in one
batch, so the work per pair is numpy arithmetic rather than Python overhead; every point is computed
exactly as it would be alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, overload

import numpy as np

from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.lens import GridTables, chunked, concat_nodes, shape_groups, stack_index
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.spatial import planar_norm

#: Bisection steps on a grid edge: ``2^-45`` of its length, about ``1e-13`` relative.
BISECTIONS = 45


#: Most grid edges bisected together (bounds the memory of the bisection).
BISECT_BATCH = 20_000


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


def sine(field: SceneField, q: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """``sin angle(grad r_S, q - q*)`` and the mask where ``grad r_S`` points against ``q - q*``."""
    return _sine_of(field.repulsive_gradient(q), q - field.goal)


def _sine_of(g: FloatArray, e: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """:func:`sine` from ``grad r_S`` and ``q - q*``."""
    cross = g[..., 0] * e[..., 1] - g[..., 1] * e[..., 0]
    norm = planar_norm(g) * planar_norm(e)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(norm > 0, cross / np.where(norm > 0, norm, 1.0), 0.0)
    opposed = (np.einsum("...i,...i->...", g, e) < 0) & (norm > 0)
    return s, opposed


_EDGES = (
    ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
    ((slice(None, -1), slice(None)), (slice(1, None), slice(None))),
)


@dataclass(frozen=True)
class EdgeScan:
    """What :func:`scan_edges` found on a run of grids, before the bisection.

    Attributes
    ----------
    zeros : list of ndarray
        Per grid, the nodes where the sine vanishes exactly.
    a, b : ndarray, shape (E, 2)
        Ends of the grid edges to bisect; ``sa`` ``(E,)`` the sine at ``a``.
    owner : ndarray of int, shape (E,)
        ``2 n + d``: the grid ``n`` and direction ``d`` (0: ``x`` edges, 1: ``y`` edges) of each edge.
    tables : tuple of ndarray, optional
        Per edge, an obstacle table valid on the whole edge (``(E, K)`` each), or None.
    """

    zeros: list[FloatArray]
    a: FloatArray
    b: FloatArray
    sa: FloatArray
    owner: np.ndarray
    tables: GridTables | None

    def points(self, roots: FloatArray) -> list[FloatArray]:
        """Per grid the points of ``Gamma``: exact zeros, roots on the ``x`` edges, roots on the ``y`` edges
        (``roots`` ``(E, 2)``: the bisected edges, in order)."""
        pieces = [[z] for z in self.zeros]
        if self.owner.size:
            order = np.argsort(self.owner, kind="stable")
            roots, owner = roots[order], self.owner[order]
            bounds = np.searchsorted(owner, np.arange(2 * len(pieces) + 1))
            for n, piece in enumerate(pieces):
                for d in range(2):
                    piece.append(roots[bounds[2 * n + d] : bounds[2 * n + d + 1]])
        return [np.concatenate(p).reshape(-1, 2) for p in pieces]


def scan_edges(
    field: SceneField,
    grids: list[tuple[FloatArray, np.ndarray]],
    node_terms: tuple[np.ndarray, FloatArray] | None = None,
    tables: GridTables | None = None,
    nodes: FloatArray | None = None,
) -> EdgeScan:
    """The exact zeros and the edges to bisect of :func:`alignment_points_many` (same arguments)."""
    flat = concat_nodes([g for g, _ in grids]) if nodes is None else nodes
    region = np.concatenate([r.ravel() for _, r in grids])
    valid = region.copy()
    s = np.zeros(flat.shape[0])
    opposed = np.zeros(flat.shape[0], dtype=bool)
    if node_terms is not None:
        # every node at once, then kept where valid: per node the same arithmetic as on the valid ones alone
        valid &= node_terms[0]
        s_all, op_all = _sine_of(node_terms[1], flat - field.goal)
        s = np.where(valid, s_all, 0.0)
        opposed = op_all & valid
    elif region.any():
        free, grad = field.free_and_gradient(flat[region])
        valid[region] = free
        inner = np.flatnonzero(region)[free]
        s[inner], opposed[inner] = _sine_of(grad[free], flat[inner] - field.goal)
    zeros: list[FloatArray] = [np.zeros((0, 2))] * len(grids)
    ends_a, ends_b, signs, owners = [], [], [], []
    offsets = np.cumsum([0] + [g.shape[0] * g.shape[1] for g, _ in grids])
    # grids of one shape (a map's congruent pairs) are scanned as one stack; per grid the points come
    # in the same (row-major) order as a scan of that grid alone
    for (ny, nx), members in shape_groups([g for g, _ in grids]).items():
        first = np.asarray(members, dtype=np.intp)
        take: slice | np.ndarray = stack_index(offsets, first, ny * nx)
        v = valid[take].reshape(-1, ny, nx)
        sg = s[take].reshape(-1, ny, nx)
        op = opposed[take].reshape(-1, ny, nx)
        stack = flat[take].reshape(-1, ny, nx, 2)
        zero = v & op & (sg == 0)
        for n, pts in zip(members, np.split(stack[zero], np.cumsum(zero.reshape(len(members), -1).sum(1))[:-1])):
            zeros[n] = pts
        for d, (a_sl, b_sl) in enumerate(_EDGES):
            a_st, b_st = (slice(None), *a_sl), (slice(None), *b_sl)
            edge = v[a_st] & v[b_st] & (sg[a_st] * sg[b_st] < 0) & (op[a_st] | op[b_st])
            if edge.any():
                ends_a.append(stack[a_st][edge])
                ends_b.append(stack[b_st][edge])
                signs.append(sg[a_st][edge])
                owners.append(np.repeat(2 * first + d, edge.reshape(len(members), -1).sum(1)))
    if not ends_a:
        empty = np.zeros((0, 2))
        return EdgeScan(zeros, empty, empty, np.zeros(0), np.zeros(0, dtype=np.intp), None)
    owner = np.concatenate(owners)
    segment: GridTables | None = None
    if tables is not None:
        grid = owner // 2
        segment = (tables[0][grid], tables[1][grid], tables[2][grid], tables[3][grid])
    return EdgeScan(zeros, np.concatenate(ends_a), np.concatenate(ends_b), np.concatenate(signs), owner, segment)


def bisect_scans(field: SceneField, scans: list[EdgeScan], limit: int = BISECT_BATCH) -> list[FloatArray]:
    """The roots ``(E_i, 2)`` of the edges of every scan, bisected together in runs of at most ``limit``
    edges (each edge's halvings are independent of the others: the same roots as scan by scan, with the
    per-call overhead of the 45 halvings paid once per run instead of once per scan)."""
    sizes = [sc.a.shape[0] for sc in scans]
    out: list[FloatArray] = []
    for run in chunked(sizes, limit):
        parts = [scans[n] for n in run if sizes[n]]
        if not parts:
            out += [np.zeros((0, 2)) for _ in run]
            continue
        tables: GridTables | None = None
        if all(sc.tables is not None for sc in parts):
            tabs = [sc.tables for sc in parts]
            width = max(t[0].shape[1] for t in tabs if t is not None)
            tables = tuple(  # type: ignore[assignment]
                np.concatenate([_widen(t[col], width) for t in tabs if t is not None]) for col in range(4)
            )
        roots = _bisect(
            field,
            np.concatenate([sc.a for sc in parts]),
            np.concatenate([sc.b for sc in parts]),
            np.concatenate([sc.sa for sc in parts]),
            tables,
        )
        pieces = iter(np.split(roots, np.cumsum([sc.a.shape[0] for sc in parts])[:-1]))
        out += [next(pieces) if sizes[n] else np.zeros((0, 2)) for n in run]
    return out


def _widen(table: np.ndarray, width: int) -> np.ndarray:
    """``table`` ``(E, K)`` padded to ``(E, width)`` with invalid entries (False, or 0.0)."""
    if table.shape[1] == width:
        return table
    pad = np.zeros((table.shape[0], width - table.shape[1]), dtype=table.dtype)
    return np.concatenate([table, pad], axis=1)


def alignment_points_many(
    field: SceneField,
    grids: list[tuple[FloatArray, np.ndarray]],
    node_terms: tuple[np.ndarray, FloatArray] | None = None,
    tables: GridTables | None = None,
    nodes: FloatArray | None = None,
) -> list[FloatArray]:
    """Points of ``Gamma`` on each grid ``(ny, nx, 2)`` restricted to its region ``(ny, nx)``.

    Grid nodes where the sine vanishes exactly are kept; every edge with a strict sign change between
    two valid nodes, one of them opposed, is bisected to ``1e-13`` of its length (one opposed end
    suffices: across a narrow gap ``grad r_S`` turns so fast that the far end of an edge crossing
    ``Gamma`` can already point with ``q - q*``; roots that are not opposed are dropped later). Per grid
    the points come as: exact zeros, roots on the ``x`` edges, roots on the ``y`` edges. ``node_terms``:
    ``field.free_and_gradient`` of every node of the grids (concatenated), if already computed; ``tables``:
    :func:`grid_tables` of the grids, for the bisection (else each segment gets its own table); ``nodes``:
    the concatenated nodes, if at hand.
    """
    if not grids:
        return []
    scan = scan_edges(field, grids, node_terms, tables, nodes)
    roots = _bisect(field, scan.a, scan.b, scan.sa, scan.tables) if scan.owner.size else np.zeros((0, 2))
    return scan.points(roots)


def _bisect(
    field: SceneField, a: FloatArray, b: FloatArray, sa: FloatArray, tables: GridTables | None = None
) -> FloatArray:
    """Roots of the sine on the segments ``a -> b`` ``(E, 2)`` by ``BISECTIONS`` halvings (``sa``: the sine
    at ``a``). With an index, each segment keeps one obstacle table for all its midpoints (the same terms
    in the same order as a per-point lookup, so the same numbers): ``tables`` (per segment, ``(E, K)`` each,
    valid on the whole segment) or the index's segment tables."""
    index = field.index
    fixed = np.zeros(a.shape[0], dtype=bool)
    every = False
    if tables is not None:
        cx, cy, r, v = tables
        fixed = np.ones(a.shape[0], dtype=bool)
        every = True
    elif index is not None:
        c, r, v, fixed = index.segment_tables(a, b)
        every = bool(fixed.all())
        if not every:
            c, r, v = c[fixed], r[fixed], v[fixed]
        cx, cy = np.ascontiguousarray(c[..., 0]), np.ascontiguousarray(c[..., 1])
    prof = field.scene.repulsion
    for _ in range(BISECTIONS):
        mid = 0.5 * (a + b)
        sm = np.empty(mid.shape[0])
        if fixed.any():
            at = mid if every else mid[fixed]
            _f, _val, grad, _h = ncore.gathered_repulsion_xy(at, cx, cy, r, v, prof, 1)
            sm[fixed] = _sine_of(grad, at - field.goal)[0]
        if not fixed.all():
            sm[~fixed] = sine(field, mid[~fixed])[0]
        left = np.sign(sm) == np.sign(sa)
        a = np.where(left[:, None], mid, a)
        sa = np.where(left, sm, sa)
        b = np.where(left[:, None], b, mid)
    return 0.5 * (a + b)


@overload
def evaluate_alignment(field: SceneField, points: FloatArray) -> AlignmentSample: ...


@overload
def evaluate_alignment(
    field: SceneField, points: FloatArray, *, return_mask: Literal[True]
) -> tuple[AlignmentSample, np.ndarray]: ...


def evaluate_alignment(
    field: SceneField, points: FloatArray, *, return_mask: bool = False
) -> AlignmentSample | tuple[AlignmentSample, np.ndarray]:
    """The opposed free points of ``points`` ``(n, 2)`` with their gains and smallest eigenvalues
    (and, with ``return_mask``, the mask ``(n,)`` of the points kept)."""
    if points.shape[0] == 0:
        empty = AlignmentSample.concat([])
        return (empty, np.zeros(0, dtype=bool)) if return_mask else empty
    if field.index is None:
        free, grad = field.free_and_gradient(points)
    else:
        # one pass of the local kernel for the gradient and the Hessian (per point the same numbers)
        _lead, free, _v, grad, hess_r = field.local_terms(points, 2)
    _s, opposed = _sine_of(grad, points - field.goal)
    keep = opposed & free
    points = points[keep]
    if field.index is None:
        k = field.alignment_gain(points)
        hess = field.hessian(points, k)
    else:
        k = field.alignment_gain(points, grad[keep])
        hess = 2.0 * k[..., None, None] * np.eye(2) + hess_r[keep]
    w = np.asarray(np.linalg.eigvalsh(hess), dtype=np.float64)
    sample = AlignmentSample(points, k, w[:, 0])
    return (sample, keep) if return_mask else sample
