"""The spatial index of the world: discs in the cells of a uniform grid, for queries near a point.

One construction (:func:`disc_cell_table`) serves every consumer: the robots' candidate discs for sensing,
lidar and the swept contact (:class:`ObstacleIndex`), the robot-robot pairs of the formation env
(:func:`close_pairs`), the auditor's zone table and nearest-surface query (:class:`ZoneIndex`); the
rejection samplers place discs one by one in its incremental form (:class:`DiscGrid`).

Sensing, lidar and the swept collision of a robot only involve the discs whose surface lies within some
``reach`` of it (the sensing range, the lidar range, or the step length). :class:`ObstacleIndex` divides the
plane into square cells and stores, for every cell, the discs whose surface comes within ``reach`` of some
point of the cell. A query is then one cell lookup per robot, independent of the obstacle count ``M``: the
candidates of robots at ``q`` ``(B, 2)`` are a ``(B, C)`` table of disc ids padded with ``-1``, ``C`` the
largest count among the queried cells. The list is complete (every disc with ``|q - c| - R <= reach`` is in
it) and may hold a few more (up to about one cell diagonal farther); the consumers filter exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: The grid never has more cells than this (the cell grows instead), so a sparse huge map stays small.
MAX_CELLS = 1 << 20
#: Cells whose Python candidate lists :meth:`ObstacleIndex.near_xy` keeps (the cache is cleared beyond).
XY_CACHE = 4096
#: Position of the padding disc: far from everything, radius 0 (gathered where an id is -1).
SENTINEL = 1e18


def disc_cell_table(
    centers: FloatArray,
    grow: FloatArray,
    limit: FloatArray,
    origin: FloatArray,
    cell: float,
    shape: tuple[int, int],
) -> tuple[IntArray, IntArray]:
    """The discs that meet each cell of a uniform grid, as a padded table: the grid's one construction.

    Cell ``(ix, iy)`` is the square ``origin + cell * [ix, ix + 1] x [iy, iy + 1]``, row ``ix * ny + iy`` of
    the table (``shape = (nx, ny)``); disc ``o`` is listed in every cell of the grid whose square comes within
    ``limit[o]`` of its centre (Euclidean distance from the centre to the closed square, compared squared),
    searched over the cells of its bounding box of half-side ``grow[o]`` (``grow >= limit`` up to rounding).

    Parameters
    ----------
    centers : array, shape (M, 2)
    grow, limit : arrays, shape (M,)
    origin : array, shape (2,)
    cell : float
    shape : (int, int)

    Returns
    -------
    table : int64 array, shape (nx * ny + 1, W)
        Per cell its discs ascending, ``-1`` padded; ``W`` the largest count (0 without any); the last row is
        the empty cell (for points off the grid).
    counts : int64 array, shape (nx * ny + 1,)
        Discs per row.
    """
    c = centers
    nx, ny = shape
    m = grow.shape[0]
    h = cell
    cx, cy = c[:, 0], c[:, 1]
    # the cells of each disc's box, clipped to the grid: one array op for the four bounds (small M pays per op)
    bounds = np.stack((cx - grow, cx + grow, cy - grow, cy + grow))
    bounds -= np.array([[origin[0]], [origin[0]], [origin[1]], [origin[1]]])
    bounds /= h
    span = np.floor(bounds, out=bounds).astype(np.int64)
    np.maximum(span, 0, out=span)
    np.minimum(span, np.array([[nx - 1], [nx - 1], [ny - 1], [ny - 1]]), out=span)
    ix0, ix1, iy0, iy1 = span
    wy = iy1 - iy0 + 1
    n = (ix1 - ix0 + 1) * wy
    disc = np.repeat(np.arange(m), n)
    ends = np.cumsum(n)
    local = np.arange(int(ends[-1]) if m else 0) - np.repeat(ends - n, n)
    wd = wy[disc]
    ix = ix0[disc] + local // wd
    iy = iy0[disc] + local % wd
    # keep the cells whose square comes within the limit of the centre (not just the box's corners)
    x0 = origin[0] + ix * h
    y0 = origin[1] + iy * h
    px, py = cx[disc], cy[disc]
    ex = np.maximum(0.0, np.maximum(x0 - px, px - x0 - h))
    ey = np.maximum(0.0, np.maximum(y0 - py, py - y0 - h))
    lim = limit[disc]
    near = ex * ex + ey * ey <= lim * lim
    disc, cell_id = disc[near], (ix * ny + iy)[near]
    order = np.argsort(cell_id, kind="stable")  # discs stay ascending within a cell
    disc, cell_id = disc[order], cell_id[order]
    counts = np.zeros(nx * ny + 1, dtype=np.int64)  # the last row: the empty cell
    counts[: nx * ny] = np.bincount(cell_id, minlength=nx * ny)
    width = int(counts.max()) if disc.size else 0
    table = np.full((nx * ny + 1, width), -1, dtype=np.int64)
    col = np.arange(disc.size) - (np.cumsum(counts) - counts)[cell_id]
    table[cell_id, col] = disc
    return table, counts


def close_pairs(points: ArrayLike, reach: float) -> IntArray:
    """Pairs ``(i, j)``, ``i < j``, of points with ``|p_i - p_j|^2 <= reach^2``, lexicographic, ``(P, 2)``.

    The broad phase of robot-robot contacts and sensing: every point is queried in an :class:`ObstacleIndex`
    of the points (radius 0, cells of side ``reach``), then the candidates are filtered exactly; the cost is
    about ``O(N)`` at a fixed density.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = p.shape[0]
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    index = ObstacleIndex(p, np.zeros(n), reach, cell=max(float(reach), 1e-9))
    ids, mask = index.candidates(p)
    first = np.broadcast_to(np.arange(n)[:, None], ids.shape)
    keep = mask & (ids > first)
    i, j = first[keep], ids[keep]
    dx = p[i, 0] - p[j, 0]
    dy = p[i, 1] - p[j, 1]
    close = dx * dx + dy * dy <= reach * reach
    return np.stack([i[close], j[close]], axis=1)


class Candidates(NamedTuple):
    """Per-robot candidate discs, gathered: ids ``(B, C)`` (``-1`` padding), their centres and radii, mask."""

    ids: IntArray
    cx: FloatArray
    cy: FloatArray
    radius: FloatArray
    mask: BoolArray


class ObstacleIndex:
    """Discs ``(centers, radii)`` in a uniform grid, for candidate queries within ``reach`` of a point.

    Parameters
    ----------
    centers : array, shape (M, 2)
        Disc centres.
    radii : array, shape (M,)
        Disc radii ``>= 0`` (pass the radii the consumer measures surfaces with, e.g. inflated by the robot).
    reach : float
        Largest surface distance a query must cover, ``>= 0`` (length units).
    cell : float, optional
        Cell side (length units); default ``max(reach, mean radius) / 2``. Smaller cells give shorter
        candidate lists and a larger table. The grid is capped at :data:`MAX_CELLS` cells.

    Notes
    -----
    Built in ``O(M (1 + (R + reach) / cell)^2)`` with numpy; the table is ``(cells + 1, C_max)`` ``int64``
    (the last row is the empty cell returned for points off the grid).
    """

    def __init__(self, centers: ArrayLike, radii: ArrayLike, reach: float, cell: float | None = None) -> None:
        c = np.array(centers, dtype=np.float64).reshape(-1, 2)
        r = np.array(radii, dtype=np.float64).reshape(-1)
        if c.shape[0] != r.shape[0]:
            raise ValueError(f"radii: {r.shape[0]} radii for {c.shape[0]} centers")
        if not (np.isfinite(c).all() and np.isfinite(r).all()):
            raise ValueError("centers, radii: must be finite")
        if (r < 0.0).any():
            raise ValueError(f"radii: must be >= 0, got min {float(r.min())!r}")
        if not (math.isfinite(reach) and reach >= 0.0):
            raise ValueError(f"reach={reach!r}: must be a finite number >= 0")
        m = r.shape[0]
        if cell is None:
            cell = 0.5 * max(float(reach), float(r.mean()) if m else 0.0, 1e-9)
        if not (math.isfinite(cell) and cell > 0.0):
            raise ValueError(f"cell={cell!r}: must be a finite number > 0")
        self.reach = float(reach)
        self.num_obstacles = m
        # the disc arrays carry one padding disc at the end: an id of -1 gathers it
        self.cx = np.concatenate((c[:, 0], [SENTINEL]))
        self.cy = np.concatenate((c[:, 1], [SENTINEL]))
        self.radius = np.concatenate((r, [0.0]))
        grow = r + self.reach
        if m:
            lo = np.array([(c[:, 0] - grow).min(), (c[:, 1] - grow).min()])
            hi = np.array([(c[:, 0] + grow).max(), (c[:, 1] + grow).max()])
        else:
            lo, hi = np.zeros(2), np.zeros(2)
        span = np.maximum(hi - lo, 1e-12)
        cell = max(float(cell), math.sqrt(float(span[0] * span[1]) / MAX_CELLS))
        self.cell = cell
        self.origin = lo
        self.shape = (math.floor(span[0] / cell) + 1, math.floor(span[1] / cell) + 1)
        self.table = self._build(c, grow)
        self._xy_cache: dict[int, list[tuple[float, float, float]]] = {}
        # the grid on plain floats, for near_xy (numpy scalars cost more than the arithmetic)
        self._xy_grid = (float(lo[0]), float(lo[1]), float(cell), self.shape[0], self.shape[1])
        self._slot_table: IntArray | None = None

    def _build(self, c: FloatArray, grow: FloatArray) -> IntArray:
        """The ``(cells + 1, C_max)`` table: in each cell's row the discs within ``reach`` of it, ascending."""
        limit = grow + 1e-9 * (self.cell + grow)  # slack for the rounding of the cell bounds: only adds candidates
        table, counts = disc_cell_table(c, grow, limit, self.origin, self.cell, self.shape)
        self.counts = counts
        return table

    @property
    def max_candidates(self) -> int:
        """``C_max``: the longest candidate list any query can return."""
        return int(self.table.shape[1])

    def cells(self, q: FloatArray) -> IntArray:
        """The cell of each point ``q`` ``(B, 2)`` (the empty last row for points off the grid), ``(B,)``."""
        nx, ny = self.shape
        f = q - self.origin
        f /= self.cell
        np.floor(f, out=f)
        ix = f[:, 0]
        iy = f[:, 1]
        # every point on the grid (the common case; NaN fails the test): no masks
        if f.size and f.min() >= 0.0 and ix.max() < nx and iy.max() < ny:
            ix *= ny
            ix += iy
            return ix.astype(np.int64)
        off = (ix < 0) | (ix >= nx) | (iy < 0) | (iy >= ny) | ~np.isfinite(ix + iy)
        ids = np.where(off, 0, ix * ny + iy).astype(np.int64)
        ids[off] = nx * ny
        return ids

    def candidates(self, q: FloatArray) -> tuple[IntArray, BoolArray]:
        """Candidate disc ids of robots at ``q`` ``(B, 2)``: ``(ids (B, C) int64 padded with -1, mask (B, C))``.

        Every disc whose surface lies within ``reach`` of ``q[b]`` is in row ``b``, ascending by id; ``C``
        is the largest count over the queried cells (0 when none has a disc).
        """
        cell = self.cells(q)
        width = int(self.counts[cell].max()) if cell.size else 0
        ids = self.table[cell, :width]
        return ids, ids >= 0

    def gather(self, q: FloatArray) -> Candidates:
        """:meth:`candidates` with their centres and radii (padding: a far-away disc of radius 0)."""
        ids, mask = self.candidates(q)
        return Candidates(ids, self.cx[ids], self.cy[ids], self.radius[ids], mask)

    def gather_slots(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Centres and radii ``cx, cy, radius`` of the candidates of robots at ``q`` ``(B, 2)``, slot-major
        ``(C, B)`` and C-contiguous (padding: the far-away disc of radius 0); the lists of :meth:`candidates`."""
        if self._slot_table is None:
            self._slot_table = np.ascontiguousarray(self.table.T)  # (C_max, cells + 1)
        cell = self.cells(q)
        width = int(self.counts[cell].max()) if cell.size else 0
        ids = self._slot_table[:width].take(cell, axis=1)
        return self.cx[ids], self.cy[ids], self.radius[ids]

    def near_xy(self, x: float, y: float) -> list[tuple[float, float, float]]:
        """The candidates of one robot at ``(x, y)`` as ``(cx, cy, R)`` floats, ascending by id.

        The single env's per-step path: pure Python after the first visit of a cell (cached per cell).
        """
        ox, oy, h, nx, ny = self._xy_grid
        fx = (x - ox) / h
        fy = (y - oy) / h
        if not (0.0 <= fx < nx and 0.0 <= fy < ny):
            return []
        cell = math.floor(fx) * ny + math.floor(fy)
        near = self._xy_cache.get(cell)
        if near is None:
            ids = self.table[cell, : self.counts[cell]]
            near = list(zip(self.cx[ids].tolist(), self.cy[ids].tolist(), self.radius[ids].tolist()))
            if len(self._xy_cache) >= XY_CACHE:
                self._xy_cache.clear()
            self._xy_cache[cell] = near
        return near


#: Relative growth of the cell over the interaction distance (absorbs the rounding of ``floor(x / cell)``).
CELL_SLACK = 1e-9


class DiscGrid:
    """The incremental form of the index, for rejection sampling of large scenes (pure Python, per-candidate
    cheap): placing ``M`` discs one by one against every placed disc costs ``O(M^2)``; with the grid a
    candidate is only tested against the discs in the 3 x 3 cells around it, which holds every disc within
    one cell of it. The samplers choose the cell at least as large as the largest interaction distance, so
    that the grid decides exactly as the full scan would.

    Ids of points in square cells of side ``cell``; :meth:`near` lists those within ``cell`` of a point.

    Parameters
    ----------
    reach : float
        The largest distance at which two placed discs interact (``> 0``); the cell is slightly larger.
    """

    def __init__(self, reach: float) -> None:
        if not (math.isfinite(reach) and reach > 0.0):
            raise ValueError(f"reach={reach!r}: must be a finite number > 0")
        self.cell = reach * (1.0 + CELL_SLACK) + 1e-12
        self._cells: dict[tuple[int, int], list[int]] = {}
        self._blocks: dict[tuple[int, int], list[int]] = {}  # near() per cell, until the next add()

    def add(self, i: int, x: float, y: float) -> None:
        """File point ``i`` at ``(x, y)``."""
        key = (math.floor(x / self.cell), math.floor(y / self.cell))
        if self._blocks:
            self._blocks.clear()
        cell = self._cells.get(key)
        if cell is None:
            self._cells[key] = [i]
        else:
            cell.append(i)

    def near(self, x: float, y: float) -> list[int]:
        """Ids of the points in the 3 x 3 cells around ``(x, y)``: every point closer than ``reach``.

        The list is shared (memoised per cell until the next :meth:`add`): do not modify it.
        """
        ix = math.floor(x / self.cell)
        iy = math.floor(y / self.cell)
        block = self._blocks.get((ix, iy))
        if block is not None:
            return block
        cells = self._cells
        out: list[int] = []
        for jx in (ix - 1, ix, ix + 1):
            for jy in (iy - 1, iy, iy + 1):
                found = cells.get((jx, jy))
                if found is not None:
                    out += found
        self._blocks[(ix, iy)] = out
        return out


# -- the auditor's zone index ------------------------------------------------------------------------------

#: Integer arrays of the zone index (``intp``, as numpy's indexing returns them).
ZoneIds = NDArray[np.intp]
#: Most cells along the longer side of a zone index (coarser cells beyond, so the table stays small).
MAX_CELLS_PER_SIDE = 512
#: Most nearest-surface candidates stored for a cell; points in cells with more are handled brute force.
MAX_SURFACE_CANDIDATES = 32


def planar_norm(v: FloatArray) -> FloatArray:
    """``np.linalg.norm(v, axis=-1)`` of 2-vectors ``(..., 2)``: the same arithmetic, ``sqrt(x x + y y)``, bit for
    bit, without numpy's reduction over a length-2 axis (several times slower on long arrays)."""
    x, y = v[..., 0], v[..., 1]
    return np.asarray(np.sqrt(x * x + y * y), dtype=np.float64)


def _rect_distance(points: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Distance from ``points`` ``(n, 2)`` to the closed rectangles ``[lo, hi]`` ``(n, 2)``."""
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.asarray(np.hypot(gap[:, 0], gap[:, 1]), dtype=np.float64)


def _rect_far(points: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Largest distance from ``points`` ``(n, 2)`` to a point of the rectangles ``[lo, hi]`` ``(n, 2)``."""
    far = np.maximum(np.abs(points - lo), np.abs(points - hi))
    return np.asarray(np.hypot(far[:, 0], far[:, 1]), dtype=np.float64)


def _pad(cells: ZoneIds, obstacles: ZoneIds, ncells: int) -> ZoneIds:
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
    """The auditor's cell table of discs with repulsion zones: which discs matter near a point.

    The repulsion of obstacle ``o`` is ``r(beta_o)`` and ``r``, ``r'``, ``r''`` are exactly zero for
    ``beta_o >= d`` (docs/theory.md, "The repulsive profile"), that is outside the open disc of radius
    ``Z_o = sqrt(d + R_o^2)`` around its centre, its repulsion zone. So at a point ``q`` only the obstacles
    whose zones contain ``q`` contribute to ``phi``, its gradient and its Hessian, and a point inside an
    obstacle is inside that obstacle's zone. The index lays a uniform grid of square cells over a box and
    stores, for every cell, the discs whose zones meet it (the grid's one construction,
    :func:`disc_cell_table`); an evaluation at ``B`` points then gathers at most ``K`` discs per point, ``K``
    the largest number of zones meeting one cell, instead of all ``M``. It also stores, per cell, the discs
    that can hold the nearest disc surface of a point in the cell (a ``cKDTree`` finds them), so the distance
    to the nearest surface (:meth:`surface_distance`) is exact too.

    Attributes
    ----------
    centers, inflated, zones : ndarray
        Obstacle centres ``(M, 2)``, inflated radii ``(M,)`` and zone radii ``(M,)``.
    origin : ndarray, shape (2,)
        Lower corner of the table; cells are squares of side ``cell``, ``shape`` of them per axis.
    zone_table : ndarray of int, shape (C + 1, K)
        Discs whose zones meet each cell (row ``C``: outside the table, empty).
    surface_table : ndarray of int, shape (C + 1, Ks)
        Discs that can hold the nearest surface of a point of each cell; ``overflow`` ``(C + 1,)``
        marks the cells (and the outside row) where every obstacle must be checked.
    """

    centers: FloatArray
    inflated: FloatArray
    zones: FloatArray
    origin: FloatArray
    cell: float
    shape: tuple[int, int]
    zone_table: ZoneIds
    surface_table: ZoneIds
    overflow: NDArray[np.bool_]

    @classmethod
    def build(
        cls, centers: ArrayLike, inflated: ArrayLike, zones: ArrayLike, lo: ArrayLike, hi: ArrayLike
    ) -> ZoneIndex:
        """Index discs of centres ``(M, 2)``, inflated radii ``(M,)`` and zone radii ``(M,)`` over the box
        ``[lo, hi]`` (``(2,)`` each; it must hold every zone: the auditor's box of a scene is
        :func:`~rantzer_envs.audit.geometry.zone_index`'s)."""
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
        big_r = np.asarray(inflated, dtype=np.float64).reshape(-1)
        z = np.asarray(zones, dtype=np.float64).reshape(-1)
        m = c.shape[0]
        box_lo = np.asarray(lo, dtype=np.float64)
        box_hi = np.asarray(hi, dtype=np.float64)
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

    def cells_of(self, q: FloatArray) -> ZoneIds:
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

    def _columns(self) -> tuple[ZoneIds, FloatArray, FloatArray, FloatArray]:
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

    def neighbours(self, q: FloatArray) -> tuple[ZoneIds, NDArray[np.bool_]]:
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


def _flatten(lists: np.ndarray) -> tuple[ZoneIds, ZoneIds]:
    """``(cell, obstacle)`` pairs from ``query_ball_point``'s array of lists."""
    lengths = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(lists))
    cells = np.repeat(np.arange(len(lists), dtype=np.intp), lengths)
    obs = np.fromiter((o for x in lists for o in x), dtype=np.intp, count=int(lengths.sum()))
    return cells, obs
