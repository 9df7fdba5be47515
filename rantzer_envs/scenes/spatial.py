"""The spatial index of the world: discs in the cells of a uniform grid, for queries near a point.

One construction (:func:`disc_cell_table`) serves every consumer: the robots' candidate discs for sensing,
lidar and the swept contact (:class:`ObstacleIndex`), the robot-robot pairs of the formation env
(:func:`close_pairs`), the auditor's zone table (:class:`~rantzer_envs.audit.index.ZoneIndex`); the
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
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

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
    ix0 = np.clip(np.floor((c[:, 0] - grow - origin[0]) / h).astype(np.int64), 0, nx - 1)
    ix1 = np.clip(np.floor((c[:, 0] + grow - origin[0]) / h).astype(np.int64), 0, nx - 1)
    iy0 = np.clip(np.floor((c[:, 1] - grow - origin[1]) / h).astype(np.int64), 0, ny - 1)
    iy1 = np.clip(np.floor((c[:, 1] + grow - origin[1]) / h).astype(np.int64), 0, ny - 1)
    wy = iy1 - iy0 + 1
    n = (ix1 - ix0 + 1) * wy
    disc = np.repeat(np.arange(m), n)
    local = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    ix = ix0[disc] + local // wy[disc]
    iy = iy0[disc] + local % wy[disc]
    # keep the cells whose square comes within the limit of the centre (not just the box's corners)
    x0 = origin[0] + ix * h
    y0 = origin[1] + iy * h
    ex = np.maximum(0.0, np.maximum(x0 - c[disc, 0], c[disc, 0] - x0 - h))
    ey = np.maximum(0.0, np.maximum(y0 - c[disc, 1], c[disc, 1] - y0 - h))
    lim = limit[disc]
    near = ex * ex + ey * ey <= lim * lim
    disc, cell_id = disc[near], (ix * ny + iy)[near]
    order = np.argsort(cell_id, kind="stable")  # discs stay ascending within a cell
    disc, cell_id = disc[order], cell_id[order]
    counts = np.bincount(cell_id, minlength=nx * ny)
    width = int(counts.max()) if counts.size and disc.size else 0
    table = np.full((nx * ny + 1, width), -1, dtype=np.int64)
    col = np.arange(disc.size) - (np.cumsum(counts) - counts)[cell_id]
    table[cell_id, col] = disc
    return table, np.append(counts, 0)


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
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r))):
            raise ValueError("centers, radii: must be finite")
        if np.any(r < 0.0):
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
        self.cx = np.append(c[:, 0], SENTINEL)
        self.cy = np.append(c[:, 1], SENTINEL)
        self.radius = np.append(r, 0.0)
        grow = r + self.reach
        if m:
            lo = np.array([float(np.min(c[:, 0] - grow)), float(np.min(c[:, 1] - grow))])
            hi = np.array([float(np.max(c[:, 0] + grow)), float(np.max(c[:, 1] + grow))])
        else:
            lo, hi = np.zeros(2), np.zeros(2)
        span = np.maximum(hi - lo, 1e-12)
        cell = max(float(cell), math.sqrt(float(span[0] * span[1]) / MAX_CELLS))
        self.cell = cell
        self.origin = lo
        self.shape = (math.floor(span[0] / cell) + 1, math.floor(span[1] / cell) + 1)
        self.table = self._build(c, grow)
        self._xy_cache: dict[int, list[tuple[float, float, float]]] = {}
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
        fx = (x - self.origin[0]) / self.cell
        fy = (y - self.origin[1]) / self.cell
        nx, ny = self.shape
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
