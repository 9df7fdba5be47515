"""The candidate discs of ``B`` robots kept from step to step: the per-robot view of a shared spatial index.

The batched env's swept contact and sensing read each robot's candidate discs slot-major ``(C_max, B)``;
:class:`SlotCandidates` keeps them and re-gathers only the robots that moved to another cell of the
:class:`~rantzer_envs.scenes.spatial.ObstacleIndex`.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.scenes.spatial import SENTINEL, ObstacleIndex

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: :class:`SlotCandidates` tabulates the candidate discs of every cell when that takes at most this many bytes.
FIELD_TABLE_BYTES = 64 << 20


class SlotCandidates:
    """The candidate discs of ``B`` robots in an :class:`ObstacleIndex`, slot-major ``(C_max, B)``, kept
    from step to step and re-gathered only for the robots that moved to another cell.

    A robot's candidates are those of its cell (:meth:`ObstacleIndex.candidates`, padded to ``C_max`` with
    the far-away disc of radius 0), so a robot that stays in its cell keeps them; at a step length well
    below the cell side most robots do. ``cx, cy, radius, r2`` (centres, radii, squared radii; views of one
    ``(4, C_max, B)`` array) are updated in place by :meth:`update`. Unless the grid is huge, the four fields
    of every cell are tabulated once (at most :data:`FIELD_TABLE_BYTES`), so an update is one gather.
    """

    def __init__(self, index: ObstacleIndex, num_robots: int) -> None:
        self.index = index
        width = index.max_candidates
        ids = np.ascontiguousarray(index.table.T)  # (C_max, cells + 1)
        self._ids = ids
        self._fields: FloatArray | None = None
        self._ids32: NDArray[np.int32] | None = None  # the compiled update's table (built on its first use)
        if 32 * ids.size <= FIELD_TABLE_BYTES:
            radius = index.radius[ids]
            # cell-major (cells + 1, 4, C_max): a gather of whole cells (take along the last axis is slow)
            self._fields = np.ascontiguousarray(
                np.stack((index.cx[ids], index.cy[ids], radius, radius * radius)).transpose(2, 0, 1)
            )
        self.data = np.zeros((4, width, num_robots))
        self.data[0:2] = SENTINEL
        self.cx, self.cy, self.radius, self.r2 = self.data
        self.cells = np.full(num_robots, -1, dtype=np.int64)  # -1: nothing gathered yet

    def __getstate__(self) -> dict[str, object]:
        state = self.__dict__.copy()
        for name in ("cx", "cy", "radius", "r2"):  # views of data (pickle would copy them apart)
            del state[name]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.cx, self.cy, self.radius, self.r2 = self.data

    def update(self, q: FloatArray, rows: IntArray | None = None, fast: ModuleType | None = None) -> None:
        """Re-gather the robots (all, or ``rows``) at ``q`` (``(B, 2)``, or ``(len(rows), 2)``) whose cell
        changed (``fast``: :mod:`~rantzer_envs.envs.nav.fast_kernels`, for a compiled update of all robots)."""
        if fast is not None and rows is None:
            index = self.index
            if self._ids32 is None:  # cell-major candidate ids: one cache line per regathered robot
                self._ids32 = np.ascontiguousarray(index.table, dtype=np.int32)
            nx, ny = index.shape
            scratch = np.empty(q.shape[0], dtype=np.int64)
            table, data = self._ids32, self.data
            fast.update_slots(
                q, index.origin, index.cell, nx, ny, self.cells, table, index.cx, index.cy, index.radius, data, scratch
            )
            return
        cells = self.index.cells(q)
        if rows is None:
            moved = np.flatnonzero(cells != self.cells)
            cols, new = moved, cells[moved]
        else:
            moved = np.flatnonzero(cells != self.cells[rows])
            cols, new = rows[moved], cells[moved]
        if cols.size == 0:
            return
        if self._fields is not None:
            self.data[:, :, cols] = self._fields.take(new, axis=0).transpose(1, 2, 0)
        else:
            ids = self._ids.take(new, axis=1)  # (C_max, moved)
            index = self.index
            radius = index.radius[ids]
            self.cx[:, cols] = index.cx[ids]
            self.cy[:, cols] = index.cy[ids]
            self.radius[:, cols] = radius
            self.r2[:, cols] = radius * radius
        self.cells[cols] = new
