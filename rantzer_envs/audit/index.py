"""Which obstacles matter near a point: a cell table over the scene, overlapping zones and their clusters.

The repulsion of obstacle ``o`` is ``r(beta_o)`` and ``r``, ``r'``, ``r''`` are exactly zero for
``beta_o >= d`` (docs/theory.md, "The repulsive profile"), that is outside the open disc of radius
``Z_o = sqrt(d + R_o^2)`` around its centre, its repulsion zone. So at a point ``q`` only the obstacles
whose zones contain ``q`` contribute to ``phi``, its gradient and its Hessian, and a point inside an
obstacle is inside that obstacle's zone. :class:`ZoneIndex` lays a uniform grid of square cells over the
scene and stores, for every cell, the obstacles whose zones meet it (the world's grid,
:func:`~rantzer_envs.scenes.spatial.disc_cell_table`);
an evaluation at ``B`` points then gathers at most ``K`` obstacles per point, ``K`` the largest number
of zones meeting one cell, instead of all ``M``. It also stores, per cell, the obstacles that can hold the
nearest obstacle surface of a point in the cell, so the distance to the nearest surface is exact too.

The connected components of the graph "zones ``i`` and ``j`` intersect" are the scene's *clusters*
(docs/theory.md, "Auditing by clusters").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.spatial import disc_cell_table

IntArray = NDArray[np.intp]

#: Most cells along the longer side of the table (coarser cells beyond, so the table stays small).
MAX_CELLS_PER_SIDE = 512
#: Most nearest-surface candidates stored for a cell; points in cells with more are handled brute force.
MAX_SURFACE_CANDIDATES = 32


def planar_norm(v: FloatArray) -> FloatArray:
    """``np.linalg.norm(v, axis=-1)`` of 2-vectors ``(..., 2)``: the same arithmetic, ``sqrt(x x + y y)``, bit for
    bit, without numpy's reduction over a length-2 axis (several times slower on long arrays)."""
    x, y = v[..., 0], v[..., 1]
    return np.asarray(np.sqrt(x * x + y * y), dtype=np.float64)


def overlapping_pairs(scene: NavScene) -> list[tuple[int, int]]:
    """Obstacle pairs ``i < j`` whose repulsion zones intersect, ``|q_i - q_j| < Z_i + Z_j``, in
    lexicographic order (a ``cKDTree`` finds the candidates: ``O(M log M)`` for a map)."""
    m = len(scene.obstacles)
    if m < 2:
        return []
    z = scene.zone_radii()
    c = scene.centers
    cand = cKDTree(c).query_pairs(2.0 * float(np.max(z)), output_type="ndarray")
    if cand.size == 0:
        return []
    i, j = np.minimum(cand[:, 0], cand[:, 1]), np.maximum(cand[:, 0], cand[:, 1])
    keep = np.linalg.norm(c[i] - c[j], axis=1) < z[i] + z[j]
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    return [(int(a), int(b)) for a, b in zip(i[order], j[order])]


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


def _rect_distance(points: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Distance from ``points`` ``(n, 2)`` to the closed rectangles ``[lo, hi]`` ``(n, 2)``."""
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.asarray(np.hypot(gap[:, 0], gap[:, 1]), dtype=np.float64)


def _rect_far(points: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Largest distance from ``points`` ``(n, 2)`` to a point of the rectangles ``[lo, hi]`` ``(n, 2)``."""
    far = np.maximum(np.abs(points - lo), np.abs(points - hi))
    return np.asarray(np.hypot(far[:, 0], far[:, 1]), dtype=np.float64)


def _pad(cells: IntArray, obstacles: IntArray, ncells: int) -> IntArray:
    """Rows ``(ncells + 1, K)`` of obstacle indices per cell, ascending, ``-1`` padded (the last row empty)."""
    order = np.lexsort((obstacles, cells))
    cells, obstacles = cells[order], obstacles[order]
    counts = np.bincount(cells, minlength=ncells)
    width = max(int(counts.max()) if counts.size else 0, 1)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    table = np.full((ncells + 1, width), -1, dtype=np.intp)
    table[cells, np.arange(cells.size) - start[cells]] = obstacles
    return table


@dataclass(frozen=True)
class ZoneIndex:
    """Cell table of a scene's obstacles (see the module docstring).

    Attributes
    ----------
    centers, inflated, zones : ndarray
        Obstacle centres ``(M, 2)``, inflated radii ``(M,)`` and zone radii ``(M,)``.
    origin : ndarray, shape (2,)
        Lower corner of the table; cells are squares of side ``cell``, ``shape`` of them per axis.
    zone_table : ndarray of int, shape (C + 1, K)
        Obstacles whose zones meet each cell (row ``C``: outside the table, empty).
    surface_table : ndarray of int, shape (C + 1, Ks)
        Obstacles that can hold the nearest surface of a point of each cell; ``overflow`` ``(C + 1,)``
        marks the cells (and the outside row) where every obstacle must be checked.
    """

    centers: FloatArray
    inflated: FloatArray
    zones: FloatArray
    origin: FloatArray
    cell: float
    shape: tuple[int, int]
    zone_table: IntArray
    surface_table: IntArray
    overflow: NDArray[np.bool_]

    @classmethod
    def build(cls, scene: NavScene, lo: ArrayLike | None = None, hi: ArrayLike | None = None) -> ZoneIndex:
        """Index ``scene`` over the box ``[lo, hi]`` (default: every zone, the goal, the start, the arena)."""
        c = np.asarray(scene.centers, dtype=np.float64).reshape(-1, 2)
        big_r, z = scene.inflated_radii, scene.zone_radii()
        m = c.shape[0]
        pts = [np.asarray(scene.goal, dtype=np.float64)[None]]
        if m:
            pts += [c - z[:, None], c + z[:, None]]
        if scene.arena is not None:
            pts.append(np.asarray(scene.arena, dtype=np.float64))
        if scene.start is not None:
            pts.append(np.asarray(scene.start, dtype=np.float64)[None])
        allp = np.concatenate(pts)
        box_lo = allp.min(axis=0) if lo is None else np.minimum(np.asarray(lo, dtype=np.float64), allp.min(axis=0))
        box_hi = allp.max(axis=0) if hi is None else np.maximum(np.asarray(hi, dtype=np.float64), allp.max(axis=0))
        extent = float(np.max(box_hi - box_lo))
        zmax = float(np.max(z)) if m else 1.0
        cell = max(0.5 * zmax, extent / MAX_CELLS_PER_SIDE, 1e-9)
        nx, ny = (np.floor((box_hi - box_lo) / cell).astype(int) + 1).tolist()
        origin = box_lo
        ncells = nx * ny
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        cell_lo = origin + cell * np.stack([ix.ravel(), iy.ravel()], axis=1)
        cell_hi = cell_lo + cell
        centre = cell_lo + 0.5 * cell
        half_diag = cell * np.sqrt(0.5)
        if m == 0:
            empty = np.full((ncells + 1, 1), -1, dtype=np.intp)
            overflow = np.zeros(ncells + 1, dtype=bool)
            return cls(c, big_r, z, origin, cell, (nx, ny), empty, empty.copy(), overflow)
        # zones meeting each cell: the world's grid construction (the cells within Z_o of each centre)
        reach = z * (1 + 1e-12)
        zone_table = disc_cell_table(c, reach, reach, origin, cell, (nx, ny))[0]
        if zone_table.shape[1] == 0:
            zone_table = np.full((ncells + 1, 1), -1, dtype=np.int64)
        tree = cKDTree(c)
        # nearest-surface candidates: an upper bound U of the surface distance over the cell from its
        # nearest centres, then every obstacle whose surface can come within U of the cell
        kq = min(4, m)
        _, near = tree.query(centre, k=kq)
        near = np.asarray(near, dtype=np.intp).reshape(ncells, kq)
        upper = np.min(
            _rect_far(c[near.ravel()], np.repeat(cell_lo, kq, 0), np.repeat(cell_hi, kq, 0)).reshape(ncells, kq)
            - big_r[near],
            axis=1,
        )
        rmax = float(np.max(big_r))
        cand = tree.query_ball_point(centre, half_diag + upper + rmax + 1e-12)
        cells, obs = _flatten(cand)
        hit = _rect_distance(c[obs], cell_lo[cells], cell_hi[cells]) - big_r[obs] <= upper[cells] + 1e-12
        cells, obs = cells[hit], obs[hit]
        counts = np.bincount(cells, minlength=ncells)
        overflow = np.concatenate([counts > MAX_SURFACE_CANDIDATES, [True]])
        keep = ~overflow[cells]
        surface_table = _pad(cells[keep], obs[keep], ncells)
        return cls(c, big_r, z, origin, cell, (nx, ny), zone_table, surface_table, overflow)

    def cells_of(self, q: FloatArray) -> IntArray:
        """Cell row of each point ``(B, 2)`` -> ``(B,)`` (``C`` for points outside the table)."""
        nx, ny = self.shape
        ij = (q - self.origin) * (1.0 / self.cell)
        np.floor(ij, out=ij)
        ix, iy = ij[:, 0], ij[:, 1]
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)  # False for nan
        return np.where(inside, ix * ny + iy, float(nx * ny)).astype(np.intp)

    def gather(self, q: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """Centres ``(B, K, 2)``, inflated radii ``(B, K)`` and valid mask ``(B, K)`` of the obstacles
        listed for each point ``(B, 2)`` (padding rows hold obstacle 0 and are invalid)."""
        rows = self._table()[self.cells_of(q)]
        return rows[..., :2], rows[..., 2], rows[..., 3] > 0

    def gather_xy(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
        """:meth:`gather` as contiguous ``(B, K)`` tables: centre x, centre y, inflated radius, valid."""
        cells = self.cells_of(q)
        safe, x, y, r = self._columns()
        rows = safe[cells]
        return x[rows], y[rows], r[rows], self.zone_table[cells] >= 0

    def free(self, q: FloatArray) -> NDArray[np.bool_]:
        """True where a point ``(B, 2)`` is finite and outside every inflated obstacle (``beta > 0`` for
        every obstacle; the obstacles a point is inside are among those listed for its cell)."""
        cells = self.cells_of(q)
        safe, x, y, r = self._columns()
        rows = safe[cells]
        dx = q[:, 0, None] - x[rows]
        dy = q[:, 1, None] - y[rows]
        rr = r[rows]
        inside = (self.zone_table[cells] >= 0) & (dx * dx + dy * dy - rr * rr <= 0)
        return np.asarray(np.all(np.isfinite(q), axis=-1) & ~inside.any(axis=1))

    def _columns(self) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
        """The zone table with padding pointing at obstacle 0, and the obstacles' x, y and inflated radius."""
        cached = self.__dict__.get("_columns_cache")
        if cached is None:
            cached = (
                np.where(self.zone_table >= 0, self.zone_table, 0),
                np.ascontiguousarray(self.centers[:, 0]),
                np.ascontiguousarray(self.centers[:, 1]),
                np.ascontiguousarray(self.inflated),
            )
            object.__setattr__(self, "_columns_cache", cached)
        return cached

    def _table(self) -> FloatArray:
        """``(C + 1, K, 4)``: centre x, centre y, inflated radius and 1.0 / 0.0 for valid rows."""
        cached = self.__dict__.get("_gathered")
        if cached is None:
            valid = self.zone_table >= 0
            safe = np.where(valid, self.zone_table, 0)
            cached = np.concatenate(
                [self.centers[safe], self.inflated[safe][..., None], valid[..., None].astype(np.float64)], axis=-1
            )
            object.__setattr__(self, "_gathered", cached)
        return np.asarray(cached)

    def segment_tables(
        self, a: FloatArray, b: FloatArray
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
        """One obstacle table per segment ``a -> b`` (``(E, 2)`` each) valid at every point of it.

        The union of the tables of the (up to) four cells at the corners of the segment's bounding box,
        without repeats, in ascending obstacle order: it covers the segment when its ends lie in the same
        or in neighbouring cells (mask ``ok`` ``(E,)``; other segments need per-point tables). Returns
        centres ``(E, K', 2)``, radii ``(E, K')``, valid ``(E, K')`` and ``ok``.
        """
        nx, ny = self.shape
        ca, cb = self.cells_of(a), self.cells_of(b)
        out = nx * ny
        ia, ja, ib, jb = ca // ny, ca % ny, cb // ny, cb % ny
        ok = (ca == cb) | ((ca != out) & (cb != out) & (np.abs(ia - ib) <= 1) & (np.abs(ja - jb) <= 1))
        corners = [ca, cb, np.where(ok & (ca != out), ia * ny + jb, out), np.where(ok & (cb != out), ib * ny + ja, out)]
        rows = np.sort(np.concatenate([self.zone_table[c] for c in corners], axis=1), axis=1)
        valid = rows >= 0
        valid[:, 1:] &= rows[:, 1:] != rows[:, :-1]
        width = max(int(valid.sum(axis=1).max()) if rows.size else 0, 1)
        # move the valid entries to the front (a stable sort keeps them ascending) and trim
        order = np.argsort(~valid, axis=1, kind="stable")[:, :width]
        rows = np.take_along_axis(rows, order, axis=1)
        valid = np.take_along_axis(valid, order, axis=1)
        safe = np.where(valid, rows, 0)
        return self.centers[safe], self.inflated[safe], valid, ok

    def box_tables(
        self, lo: FloatArray, hi: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
        """One obstacle table per axis-aligned box ``[lo, hi]`` (``(P, 2)`` each), valid at every point of it:
        the obstacles whose zones meet the box, ascending, as contiguous ``(P, K')`` tables of centre x,
        centre y, inflated radius and valid (padding rows hold obstacle 0 and are invalid).

        Every obstacle whose zone contains a point of the box is listed, in ascending order as in the
        cell tables, so the kernel sums the same terms in the same order as with a per-point lookup.
        """
        lo = np.asarray(lo, dtype=np.float64).reshape(-1, 2)
        hi = np.asarray(hi, dtype=np.float64).reshape(-1, 2)
        boxes = lo.shape[0]
        if self.centers.shape[0] == 0 or boxes == 0:
            empty = np.zeros((boxes, 1))
            return empty, empty.copy(), empty.copy(), np.zeros((boxes, 1), dtype=bool)
        tree = self.__dict__.get("_tree")
        if tree is None:
            tree = cKDTree(self.centers)
            object.__setattr__(self, "_tree", tree)
        centre, half = 0.5 * (lo + hi), 0.5 * np.hypot(hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1])
        cand = tree.query_ball_point(centre, half + float(np.max(self.zones)) * (1 + 1e-12) + 1e-12)
        box, obs = _flatten(cand)
        hit = _rect_distance(self.centers[obs], lo[box], hi[box]) <= self.zones[obs] * (1 + 1e-12)
        table = _pad(box[hit], obs[hit], boxes)[:boxes]
        valid = table >= 0
        safe = np.where(valid, table, 0)
        _safe, x, y, r = self._columns()
        return x[safe], y[safe], r[safe], valid

    def neighbours(self, q: FloatArray) -> tuple[IntArray, NDArray[np.bool_]]:
        """Obstacle table ``(B, K)`` (indices, ``-1`` padded) and its valid mask for points ``(B, 2)``:
        a superset of the obstacles whose zones contain each point."""
        rows = self.zone_table[self.cells_of(q)]
        return rows, rows >= 0

    def surface_distance(self, q: FloatArray) -> FloatArray:
        """Distance from each point ``(B, 2)`` to the nearest inflated obstacle surface ``(B,)``, exactly
        as the minimum over all obstacles (``inf`` without obstacles)."""
        q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        if self.centers.shape[0] == 0:
            return np.full(q.shape[0], np.inf)
        cells = self.cells_of(q)
        rows = self.surface_table[cells]
        valid = rows >= 0
        safe = np.where(valid, rows, 0)
        dist = planar_norm(q[:, None, :] - self.centers[safe]) - self.inflated[safe]
        out = np.min(np.where(valid, dist, np.inf), axis=1)
        brute = np.flatnonzero(self.overflow[cells])
        for chunk in np.array_split(brute, max(1, brute.size // 4096 + 1)):
            if chunk.size:
                diff = q[chunk, None, :] - self.centers
                out[chunk] = np.min(planar_norm(diff) - self.inflated, axis=-1)
        return np.asarray(out, dtype=np.float64)


def _flatten(lists: np.ndarray) -> tuple[IntArray, IntArray]:
    """``(cell, obstacle)`` pairs from ``query_ball_point``'s array of lists."""
    lengths = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(lists))
    cells = np.repeat(np.arange(len(lists), dtype=np.intp), lengths)
    obs = np.fromiter((o for x in lists for o in x), dtype=np.intp, count=int(lengths.sum()))
    return cells, obs
