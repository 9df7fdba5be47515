"""Lens grids over overlapping zones and the repulsion at their nodes, batched over all pairs of a scene.

For every pair of overlapping zones a grid graded towards the gap between the two discs covers their
lens (docs/theory.md, "How the auditor computes it"). The grids of many pairs are evaluated in one batch
(at most ``CHUNK_NODES`` nodes at a time), each with one obstacle table (the zones meeting its bounding
box); a grid that is a translate of an earlier one, with the same neighbours (a map's congruent pairs),
takes that grid's repulsion at its nodes (docs/theory.md, "Auditing by clusters").
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import numpy as np

from rantzer_envs.audit.field import SceneField
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.spatial import planar_norm

#: Geometric growth of the graded grid spacing away from a gap.
GROWTH = 1.06


#: Most grid nodes evaluated in one batch (bounds the memory of an audit).
CHUNK_NODES = 250_000


def graded_axis(lo: float, hi: float, center: float, h0: float, hmax: float) -> FloatArray:
    """:func:`_graded_axis` (read-only; congruent pairs of a map share their axes)."""
    return _graded_axis(float(lo), float(hi), float(center), float(h0), float(hmax))


@functools.lru_cache(maxsize=4096)
def _graded_axis(lo: float, hi: float, center: float, h0: float, hmax: float) -> FloatArray:
    """Sorted nodes covering ``[lo, hi]``: spacing ``h0`` at ``center``, growing by ``GROWTH`` up to ``hmax``.

    The nodes are ``center +- (h_0 + ... + h_n)`` with ``h_{i+1} = min(GROWTH h_i, hmax)``, the last one on
    each side clipped to the end (the running sums are accumulated in order, as a loop would).
    """
    center = min(max(center, lo), hi)
    out = [np.array([center])]
    growth_steps = int(np.ceil(np.log(max(hmax / h0, 1.0)) / np.log(GROWTH))) + 1
    for sign, end in ((1.0, hi), (-1.0, lo)):
        span = sign * (end - center)
        if span <= 0:
            continue
        count = growth_steps + int(np.ceil(span / hmax)) + 2
        h = np.empty(count)
        h[0] = h0
        for n in range(1, min(count, growth_steps + 1)):
            h[n] = min(h[n - 1] * GROWTH, hmax)
        h[growth_steps + 1 :] = hmax
        x = np.cumsum(np.concatenate([[center], sign * h]))[1:]
        past = np.flatnonzero(sign * (end - x) <= 0)
        x = x[: past[0] + 1]
        x[-1] = end
        out.append(x)
    nodes = np.unique(np.concatenate(out))
    nodes.flags.writeable = False
    return nodes


def pair_grid(scene: NavScene, i: int, j: int) -> tuple[FloatArray, np.ndarray]:
    """A grid ``(nv, nu, 2)`` over the lens of zones ``i, j``, graded towards their gap, and the mask
    ``(nv, nu)`` of its nodes inside both zones. The grid spans the lens's extent along the centre line
    and, across it, the lens's height plus one node on each side."""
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
    # keep the rows that can meet the lens, |v| < half its height, and one more on each side: every node
    # inside both zones and every edge between two of them stay as they were
    mid = (dist * dist + z[i] ** 2 - z[j] ** 2) / (2.0 * dist)
    if 0.0 <= mid <= dist and mid * mid < z[i] ** 2:
        height = float(np.sqrt(z[i] ** 2 - mid * mid))
        lo_row = max(int(np.searchsorted(v, -height, side="left")) - 1, 0)
        hi_row = min(int(np.searchsorted(v, height, side="right")) + 1, v.size)
        v = v[lo_row:hi_row]
    grid = c[i] + u[None, :, None] * u_hat + v[:, None, None] * v_hat
    region = (planar_norm(grid - c[i]) < z[i]) & (planar_norm(grid - c[j]) < z[j])
    return grid, region


def pair_grids(scene: NavScene, pairs: list[tuple[int, int]]) -> Iterator[tuple[FloatArray, np.ndarray]]:
    """:func:`pair_grid` of each pair in turn; a pair that is a translate of an earlier one (the same centre
    offset, radii and zones to :data:`CONGRUENCE_UNIT`: a map's congruent pairs) gets that pair's grid
    moved by the offset between their first discs (equal to rounding) and the region of the moved nodes.

    The region is tested anew only at the nodes within ``10 CONGRUENCE_UNIT`` of a zone's edge: every other
    node is farther from both edges than the moved copy and the pair's offset can differ, so it keeps the
    first pair's answer, which is then the answer of the full test."""
    c, big_r, z = scene.centers, scene.inflated_radii, scene.zone_radii()
    seen: dict[bytes, tuple[FloatArray, FloatArray, np.ndarray, np.ndarray]] = {}
    for i, j in pairs:
        shape = np.array([c[j, 0] - c[i, 0], c[j, 1] - c[i, 1], big_r[i], big_r[j], z[i], z[j]])
        key = np.round(shape / CONGRUENCE_UNIT).tobytes()
        known = seen.get(key)
        if known is None:
            grid, region = pair_grid(scene, i, j)
            margin = 10.0 * CONGRUENCE_UNIT
            to_i, to_j = planar_norm(grid - c[i]) - z[i], planar_norm(grid - c[j]) - z[j]
            edge = np.flatnonzero((np.abs(to_i) < margin) | (np.abs(to_j) < margin))
            seen[key] = (grid, c[i], region, edge)
            yield grid, region
        else:
            first, origin, first_region, edge = known
            grid = first + (c[i] - origin)
            region = first_region.copy()
            near = grid.reshape(-1, 2)[edge]
            region.flat[edge] = (planar_norm(near - c[i]) < z[i]) & (planar_norm(near - c[j]) < z[j])
            yield grid, region


def zone_grid(scene: NavScene, o: int, points_per_axis: int = 300) -> tuple[FloatArray, np.ndarray]:
    """A uniform grid over the bounding box of zone ``o`` and the mask of its nodes inside the zone
    (the full search over every zone, used to cross-check)."""
    c, z = scene.centers[o], float(scene.zone_radii()[o])
    x = np.linspace(c[0] - z, c[0] + z, points_per_axis)
    y = np.linspace(c[1] - z, c[1] + z, points_per_axis)
    grid = np.stack(np.meshgrid(x, y), axis=-1)
    return grid, planar_norm(grid - c) < z


def shape_groups(grids: list[FloatArray]) -> dict[tuple[int, int], list[int]]:
    """Indices of ``grids`` ``(ny, nx, 2)`` grouped by ``(ny, nx)``, ascending within a group."""
    groups: dict[tuple[int, int], list[int]] = {}
    for n, grid in enumerate(grids):
        groups.setdefault((grid.shape[0], grid.shape[1]), []).append(n)
    return groups


def stack_index(offsets: np.ndarray, members: np.ndarray, size: int) -> slice | np.ndarray:
    """Index of the nodes of the grids ``members`` (each ``size`` nodes, starting at ``offsets``) in the
    concatenated nodes, grid after grid: a slice when they are consecutive (a map's congruent pairs),
    else an index array ``(len(members), size)``."""
    start = offsets[members]
    if np.all(start == start[0] + size * np.arange(members.size)):
        return slice(int(start[0]), int(start[0]) + size * members.size)
    return np.asarray(start[:, None] + np.arange(size)[None, :])


def local_minima(values: FloatArray) -> np.ndarray:
    """Mask of the finite entries of ``values`` ``(P, ny, nx)`` no larger than any of their (up to) 8
    neighbours in the same ``(ny, nx)`` grid.

    No larger than its 8 neighbours is no larger than the least of its 3 x 3 block (itself included),
    which is taken along ``x``, then along ``y``: comparisons only, the same tests as one per neighbour.
    """
    p, ny, nx = values.shape
    val = np.full((p, ny + 2, nx + 2), np.inf)
    val[:, 1:-1, 1:-1] = values
    rows = np.minimum(np.minimum(val[:, :, :-2], val[:, :, 1:-1]), val[:, :, 2:])
    block = np.minimum(np.minimum(rows[:, :-2], rows[:, 1:-1]), rows[:, 2:])
    return np.asarray(np.isfinite(values) & (values <= block))


def concat_nodes(grids: list[FloatArray]) -> FloatArray:
    """The nodes of ``grids`` ``(ny, nx, 2)``, grid after grid, row-major: ``(N, 2)``."""
    return np.concatenate([g.reshape(-1, 2) for g in grids])


def grid_minima_many(
    field: SceneField,
    grids: list[FloatArray],
    k: float,
    node_terms: tuple[np.ndarray, FloatArray] | None = None,
    nodes: FloatArray | None = None,
) -> list[FloatArray]:
    """Nodes of each grid ``(ny, nx, 2)`` where ``|grad phi_k|^2`` is no larger than at its 8 neighbours
    (non-free nodes count as ``+inf``), the gradients of all grids evaluated in one batch (or taken from
    ``node_terms``, ``field.free_and_gradient`` of the concatenated nodes ``nodes``)."""
    flat = concat_nodes(grids) if nodes is None else nodes
    free, grad_r = field.free_and_gradient(flat) if node_terms is None else node_terms
    # every node at once (nan where not free, then +inf): the same arithmetic per node as on the free ones
    g = 2.0 * k * (flat - field.goal) + grad_r
    sq = np.where(free, g[:, 0] * g[:, 0] + g[:, 1] * g[:, 1], np.inf)
    offsets = np.cumsum([0] + [g.shape[0] * g.shape[1] for g in grids])
    out: list[FloatArray] = [np.zeros((0, 2))] * len(grids)
    # grids of one shape (a map's congruent pairs) are compared as one stack: the same node tests
    for shape, members in shape_groups(grids).items():
        ny, nx = shape
        is_min = local_minima(sq[stack_index(offsets, np.asarray(members, dtype=np.intp), ny * nx)].reshape(-1, ny, nx))
        for row, n in enumerate(members):
            out[n] = grids[n][is_min[row]]
    return out


GridTables = tuple[FloatArray, FloatArray, FloatArray, np.ndarray]


def grid_tables(field: SceneField, grids: list[FloatArray]) -> GridTables | None:
    """One obstacle table per grid ``(ny, nx, 2)`` valid at all its nodes and on every edge between them
    (:meth:`~rantzer_envs.scenes.spatial.ZoneIndex.box_tables` of each grid's bounding box), or None without
    an index."""
    if field.index is None:
        return None
    # a grid is a (rotated) lattice c + u u_hat + v v_hat: its extreme coordinates are at its corners (to
    # rounding, which the tables' margin covers)
    corners = np.stack([g[[0, 0, -1, -1], [0, -1, 0, -1]] for g in grids])
    return field.index.box_tables(corners.min(axis=1), corners.max(axis=1))


def grid_terms(
    field: SceneField,
    grids: list[FloatArray],
    tables: GridTables,
    nodes: FloatArray | None = None,
    *,
    share: bool = True,
) -> tuple[np.ndarray, FloatArray]:
    """``field.free_and_gradient`` of the concatenated nodes of ``grids`` (``nodes``, if at hand), each grid
    evaluated with its own table from :func:`grid_tables` (the same terms in the same order as the
    per-point lookup of the index, so the same numbers, without looking every node up).

    With ``share`` a grid that is a translate of an earlier one (:func:`congruent_classes`: a map's
    congruent pairs with the same neighbours) takes that grid's terms at its corresponding nodes, equal
    to rounding instead of bit for bit; ``share=False`` evaluates every grid."""
    flat = concat_nodes(grids) if nodes is None else nodes
    counts = np.array([g.shape[0] * g.shape[1] for g in grids], dtype=np.intp)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    first = congruent_classes(grids, tables) if share else np.arange(len(grids))
    reps = np.flatnonzero(first == np.arange(len(grids)))
    rep_nodes = np.concatenate([flat[offsets[n] : offsets[n + 1]] for n in reps])
    cx, cy, r, valid = (np.repeat(t[reps], counts[reps], axis=0) for t in tables)
    free_r, _value, grad_r, _hess = ncore.gathered_repulsion_xy(rep_nodes, cx, cy, r, valid, field.scene.repulsion, 1)
    if reps.size == len(grids):
        return free_r, grad_r
    # every grid takes the nodes' terms of the first grid of its class
    rep_start = np.zeros(len(grids), dtype=np.intp)
    rep_start[reps] = np.concatenate([[0], np.cumsum(counts[reps])[:-1]])
    src = np.concatenate([rep_start[first[n]] + np.arange(counts[n]) for n in range(len(grids))])
    return free_r[src], grad_r[src]


#: Two lens grids are translates when their nodes and obstacle tables, relative to their first node, agree
#: after rounding to this many length units (the same neighbourhood up to rounding).
CONGRUENCE_UNIT = 1e-9


def congruent_classes(grids: list[FloatArray], tables: GridTables) -> np.ndarray:
    """For each grid ``(ny, nx, 2)`` the first grid that is its translate, ``(n,)``: the same shape, nodes at
    the same offsets from the first node, and the same obstacles (table entries in order: centre offsets
    and inflated radii) to :data:`CONGRUENCE_UNIT`. Their repulsion terms at corresponding nodes agree to
    rounding (the same differences ``q - q_o`` up to the rounding of the coordinates)."""
    cx, cy, r, valid = tables
    first = np.arange(len(grids))
    seen: dict[bytes, int] = {}
    for n, g in enumerate(grids):
        p0 = g[0, 0]
        rel = np.concatenate(
            [
                (g[[0, -1, -1], [-1, 0, -1]] - p0).ravel(),
                np.where(valid[n], cx[n] - p0[0], 0.0),
                np.where(valid[n], cy[n] - p0[1], 0.0),
                np.where(valid[n], r[n], 0.0),
            ]
        )
        key = np.array(g.shape[:2]).tobytes() + valid[n].tobytes() + np.round(rel / CONGRUENCE_UNIT).tobytes()
        first[n] = seen.setdefault(key, n)
    return first


def chunked(sizes: list[int], limit: int = CHUNK_NODES) -> Iterator[list[int]]:
    """Consecutive runs of indices whose ``sizes`` sum to at most ``limit`` (a run holds at least one)."""
    run: list[int] = []
    total = 0
    for n, size in enumerate(sizes):
        if run and total + size > limit:
            yield run
            run, total = [], 0
        run.append(n)
        total += size
    if run:
        yield run
