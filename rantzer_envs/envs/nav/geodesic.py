"""Geodesic (obstacle-aware) distance to the goal on a grid, for the ``progress_metric="geodesic"`` reward.

The Euclidean progress reward ``d_prev - d`` is the same trap as the paper's attractive potential: behind an
obstacle, every way around it first *loses* reward. PointNav benchmarks (Habitat) reward the decrease of the
**geodesic** distance instead, the length of the shortest obstacle-free path to the goal; a potential-based
shaping term of this kind leaves the optimal policy unchanged (Ng, Harada and Russell, 1999) and points the
reward around obstacles.

:class:`GeodesicGrid` computes that distance with scipy's Dijkstra on the 8-connected grid of cell centres
of an arena (spacing ``h``; a node is free when it lies outside every inflated obstacle disc), from a virtual
goal node linked to the free nodes within ``1.5 h`` of the goal. The distance at a point ``q`` is
``min_c (D[c] + |q - c|)`` over the four grid nodes around ``q``, and ``|q - q*|`` itself within ``1.5 h``
of the goal (where the virtual goal node's links reach). Grid paths are octile, so in open space
the distance is within ``sqrt(4 - 2 sqrt 2) - 1 < 8.3%`` above the Euclidean one; gaps narrower than about
``h`` are closed. With a ``clearance`` ``c > 0`` a path must also keep ``c`` from every surface, so surface gaps
narrower than about ``2 c`` are closed too (the narrow pairs of random scenes, which a policy trained with
noisy actions cannot thread): the nodes within ``c`` of a surface but outside the disc take the distance of the
nearest node that keeps the clearance plus the straight line to it (scipy's Euclidean distance transform), so
the field stays continuous up to the obstacles. Nodes the goal cannot reach (inside obstacles, or cut off) get
``D_max + |c - q*|``, above every reachable value, so the distance is finite everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import distance_transform_edt
from scipy.sparse.csgraph import dijkstra

Arena = tuple[tuple[float, float], tuple[float, float]]


class GeodesicGrid:
    """The grid of one arena at spacing ``h``; :meth:`field` solves a scene, :meth:`lookup` reads fields.

    Parameters
    ----------
    arena : ((xmin, ymin), (xmax, ymax))
        The walls.
    h : float
        Grid spacing (length units), ``> 0``; the arena must span at least two cells per axis.
    clearance : float
        The distance a path keeps from every surface (length units), ``>= 0``.
    """

    def __init__(self, arena: Arena, h: float, clearance: float = 0.0) -> None:
        (x0, y0), (x1, y1) = arena
        if not (h > 0 and math.isfinite(h)):
            raise ValueError(f"geodesic_resolution={h!r}: must be a finite number > 0")
        if not (clearance >= 0 and math.isfinite(clearance)):
            raise ValueError(f"geodesic_clearance={clearance!r}: must be a finite number >= 0")
        nx = math.floor((x1 - x0) / h)
        ny = math.floor((y1 - y0) / h)
        if nx < 2 or ny < 2:
            raise ValueError(f"geodesic_resolution={h!r}: the arena {arena} must span at least 2 grid cells per axis")
        self.arena = arena
        self.h = float(h)
        self.clearance = float(clearance)
        self.shape = (ny, nx)
        # node centres, the cell grid centred in the arena
        ox = x0 + 0.5 * ((x1 - x0) - (nx - 1) * h)
        oy = y0 + 0.5 * ((y1 - y0) - (ny - 1) * h)
        self.origin = (ox, oy)
        xs = ox + h * np.arange(nx)
        ys = oy + h * np.arange(ny)
        gx, gy = np.meshgrid(xs, ys, indexing="xy")
        self.nodes = np.stack((gx.ravel(), gy.ravel()), axis=1)
        idx = np.arange(nx * ny).reshape(ny, nx)
        diag = h * math.sqrt(2.0)
        edges = (
            (idx[:, :-1], idx[:, 1:], h),
            (idx[:-1, :], idx[1:, :], h),
            (idx[:-1, :-1], idx[1:, 1:], diag),
            (idx[:-1, 1:], idx[1:, :-1], diag),
        )
        self._a = np.concatenate([a.ravel() for a, _, _ in edges])
        self._b = np.concatenate([b.ravel() for _, b, _ in edges])
        self._w = np.concatenate([np.full(a.size, w) for a, _, w in edges])

    @property
    def size(self) -> int:
        """Number of grid nodes."""
        return self.shape[0] * self.shape[1]

    def field(self, centers: ArrayLike, inflated: Sequence[float] | NDArray[np.float64], goal: ArrayLike) -> NDArray:
        """Distances ``(size,)`` of every node to ``goal`` around the discs ``(centers, inflated)``."""
        n = self.size
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
        r = np.asarray(inflated, dtype=np.float64).reshape(-1)
        g = np.asarray(goal, dtype=np.float64).reshape(2)
        px, py = self.nodes[:, 0], self.nodes[:, 1]
        free = np.ones(n, dtype=bool)
        clear = free if self.clearance == 0 else np.ones(n, dtype=bool)
        for (cx, cy), rk in zip(c.tolist(), r.tolist()):
            d2 = (px - cx) ** 2 + (py - cy) ** 2
            free &= d2 > rk * rk
            if clear is not free:
                clear &= d2 > (rk + self.clearance) ** 2
        keep = clear[self._a] & clear[self._b]
        to_goal = np.hypot(px - g[0], py - g[1])
        near = np.flatnonzero(clear & (to_goal <= 1.5 * self.h))
        if near.size == 0 and clear is not free:  # the goal itself lies within the clearance of a surface
            near = np.flatnonzero(clear & (to_goal <= 1.5 * self.h + self.clearance + self.h))
        rows = np.concatenate((self._a[keep], np.full(near.size, n)))
        cols = np.concatenate((self._b[keep], near))
        weights = np.concatenate((self._w[keep], to_goal[near]))
        graph = sp.csr_matrix((weights, (rows, cols)), shape=(n + 1, n + 1))
        dist = np.asarray(dijkstra(graph, directed=False, indices=[n]))[0, :n]
        if clear is not free:
            band = free & ~clear
            if band.any() and clear.any():
                ny, nx = self.shape
                _, (iy, ix) = distance_transform_edt(~clear.reshape(ny, nx), return_indices=True)
                nearest = (iy * nx + ix).ravel()[band]
                dist[band] = dist[nearest] + np.hypot(px[band] - px[nearest], py[band] - py[nearest])
        reached = np.isfinite(dist)
        top = float(dist[reached].max()) if reached.any() else 0.0
        dist[~reached] = top + to_goal[~reached]
        return dist

    def corners(self, q: NDArray[np.float64]) -> NDArray[np.intp]:
        """Indices ``(B, 4)`` of the grid nodes around the points ``q`` ``(B, 2)`` (clamped to the grid)."""
        ny, nx = self.shape
        fx = (q[:, 0] - self.origin[0]) / self.h
        fy = (q[:, 1] - self.origin[1]) / self.h
        ix = np.clip(np.floor(fx).astype(np.intp), 0, nx - 2)
        iy = np.clip(np.floor(fy).astype(np.intp), 0, ny - 2)
        base = iy * nx + ix
        return np.stack((base, base + 1, base + nx, base + nx + 1), axis=1)

    def lookup(self, fields: NDArray[np.float64], q: ArrayLike, goal: ArrayLike) -> NDArray[np.float64]:
        """Geodesic distances ``(B,)`` at points ``q`` ``(B, 2)``, row ``i`` read from ``fields[i]``.

        ``fields`` is ``(B, size)`` (or ``(size,)``, shared by every point); ``goal`` ``(B, 2)`` or ``(2,)``
        is the goal each field was solved for.
        """
        pts = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        idx = self.corners(pts)
        if fields.ndim == 1:
            values = fields[idx]
        else:
            values = np.take_along_axis(fields, idx, axis=1)
        offsets = self.nodes[idx] - pts[:, None, :]
        out = np.min(values + np.hypot(offsets[..., 0], offsets[..., 1]), axis=1)
        direct = np.hypot(*(pts - np.asarray(goal, dtype=np.float64)).T)
        near = direct <= 1.5 * self.h
        out[near] = np.minimum(out[near], direct[near])
        return out

    def distance(self, field: NDArray[np.float64], x: float, y: float, goal: tuple[float, float]) -> float:
        """The geodesic distance at one point ``(x, y)`` (plain floats; the single env's hot path)."""
        ny, nx = self.shape
        h = self.h
        direct = math.hypot(x - goal[0], y - goal[1])
        if direct <= 1.5 * h:
            best = direct
        else:
            best = math.inf
        ix = min(max(math.floor((x - self.origin[0]) / h), 0), nx - 2)
        iy = min(max(math.floor((y - self.origin[1]) / h), 0), ny - 2)
        for jy in (iy, iy + 1):
            cy = self.origin[1] + h * jy
            for jx in (ix, ix + 1):
                cx = self.origin[0] + h * jx
                value = float(field[jy * nx + jx]) + math.hypot(x - cx, y - cy)
                if value < best:
                    best = value
        return best
