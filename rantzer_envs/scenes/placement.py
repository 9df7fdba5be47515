"""A hash grid of placed discs for rejection sampling of large scenes (pure Python, per-candidate cheap).

Placing ``M`` discs one by one against every placed disc costs ``O(M^2)``; with the grid a candidate is only
tested against the discs in the 3 x 3 cells around it, which holds every disc within one cell of it. The
``forest`` preset choose the cell at least as large as
the largest interaction distance, so that the grid decides exactly as the full scan would.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

#: Relative growth of the cell over the interaction distance (absorbs the rounding of ``floor(x / cell)``).
CELL_SLACK = 1e-9


class DiscGrid:
    """Ids of points in square cells of side ``cell``; :meth:`near` lists those within ``cell`` of a point.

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


class ZoneRaster:
    """Square cells lying wholly inside some disc (a repulsion zone): points there need no exact test.

    A cell is marked when all four corners lie inside one disc ``|p - c| < z`` with a relative margin of
    ``1e-9`` (a disc is convex, so every point of the cell is inside; the margin dwarfs the rounding of
    ``|p - c|^2 - R^2 < d``). :meth:`inside` is then a sufficient test for "in some zone".

    Parameters
    ----------
    centers : array, shape (M, 2)
    zones : array, shape (M,)
        Disc radii ``z = sqrt(d + R^2)``.
    cell : float
        Cell side (``> 0``).
    """

    def __init__(self, centers: NDArray[np.float64], zones: NDArray[np.float64], cell: float) -> None:
        self.cell = float(cell)
        self.origin = (float(np.min(centers[:, 0] - zones)), float(np.min(centers[:, 1] - zones)))
        nx = int((np.max(centers[:, 0] + zones) - self.origin[0]) // cell) + 1
        ny = int((np.max(centers[:, 1] + zones) - self.origin[1]) // cell) + 1
        self.shape = (nx, ny)
        marked = np.zeros(nx * ny, dtype=bool)
        h = self.cell
        ix0 = ((centers[:, 0] - zones - self.origin[0]) // h).astype(np.int64)
        iy0 = ((centers[:, 1] - zones - self.origin[1]) // h).astype(np.int64)
        span = int(np.ceil(2.0 * float(zones.max()) / h)) + 1
        offsets = np.arange(span)
        for a in offsets:  # a span x span window of cells per disc, one column of the window at a time
            ix = ix0 + a
            x0 = self.origin[0] + ix * h
            fx = np.maximum(np.abs(x0 - centers[:, 0]), np.abs(x0 + h - centers[:, 0]))  # farther corner, in x
            for b in offsets:
                iy = iy0 + b
                y0 = self.origin[1] + iy * h
                fy = np.maximum(np.abs(y0 - centers[:, 1]), np.abs(y0 + h - centers[:, 1]))
                ok = (fx * fx + fy * fy < zones * zones * (1.0 - 1e-9)) & (ix < nx) & (iy < ny)
                marked[(ix * ny + iy)[ok]] = True
        self._marked = marked.tobytes()

    def inside(self, x: float, y: float) -> bool:
        """True when ``(x, y)`` lies in a marked cell (hence inside some disc); False says nothing."""
        fx = (x - self.origin[0]) / self.cell
        fy = (y - self.origin[1]) / self.cell
        nx, ny = self.shape
        if not (0.0 <= fx < nx and 0.0 <= fy < ny):
            return False
        return self._marked[int(fx) * ny + int(fy)] == 1
