"""A raster of the cells lying wholly inside some repulsion zone, for rejection sampling of free points.

The discs placed one by one are indexed by :class:`~rantzer_envs.scenes.spatial.DiscGrid`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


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
