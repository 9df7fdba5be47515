"""A hash grid of placed discs for rejection sampling of large scenes (pure Python, per-candidate cheap).

Placing ``M`` discs one by one against every placed disc costs ``O(M^2)``; with the grid a candidate is only
tested against the discs in the 3 x 3 cells around it, which holds every disc within one cell of it. The
``forest`` preset choose the cell at least as large as
the largest interaction distance, so that the grid decides exactly as the full scan would.
"""

from __future__ import annotations

import math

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
