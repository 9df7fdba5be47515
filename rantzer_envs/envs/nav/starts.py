"""Random starts for many rows of one scene in one numpy pass, with exactly the draws of :func:`sample_start`.

:func:`~rantzer_envs.envs.nav.sampler.sample_start` draws uniforms from a row's generator in blocks of
:data:`~rantzer_envs.envs.nav.sampler.BLOCK` (a fresh block at each call), turns consecutive pairs into
points of the arena shrunk by the wall margin and returns the first point outside every repulsion zone
(``beta = |p - c|^2 - R^2 >= d`` for every obstacle). :class:`StartSampler` does the same for all resetting
rows of a batched env at once: one block per row, every point of every row tested in numpy with the same
floating-point operations, the first free point of each row kept, another block only for the rows that found
none. The starts and the generators' states afterwards are those of the per-row calls
(``tests/envs/test_nav_starts.py``), so a batched row and a single env seeded alike start at the same point.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.nav.row_stock import PicklesFast
from rantzer_envs.envs.nav.sampler import BLOCK, GRID_MIN, WALL_MARGIN
from rantzer_envs.scenes.model import NavScene, Point
from rantzer_envs.scenes.spatial import SENTINEL, ObstacleIndex

#: Points tested per row before the rest of its block (most rows find a free start among the first few).
FIRST_POINTS = 32
#: Points :func:`sample_start` tries before it gives up (200 rounds of 500 tries).
MAX_POINTS = 200 * 500
#: Relative and absolute growth of the zone radii the candidate index is built with (it only adds candidates).
_ZONE_SLACK = 1e-9


class StartSampler(PicklesFast):
    """Draws starts for rows of one ``scene`` (which has no start of its own) inside ``arena``.

    Scenes of more than :data:`~rantzer_envs.envs.nav.sampler.GRID_MIN` obstacles test each point against
    the discs of an :class:`~rantzer_envs.scenes.spatial.ObstacleIndex` of the repulsion zones (every zone
    that may hold the point), smaller ones against every obstacle; either way the decision is the exact test
    of :func:`~rantzer_envs.envs.nav.sampler.free_point`.
    """

    def __init__(self, scene: NavScene, arena: tuple[Point, Point], fast: ModuleType | None = None) -> None:
        self.scene = scene
        self.fast = fast  # fast_kernels: the points of each block tested in compiled code (the same starts)
        self.d = float(scene.repulsion.d)
        margin = WALL_MARGIN + scene.robot_radius
        lo, hi = arena
        # the arithmetic of free_point, on the same floats
        self.x0, self.y0 = lo[0] + margin, lo[1] + margin
        self.wx, self.wy = hi[0] - lo[0] - 2 * margin, hi[1] - lo[1] - 2 * margin
        centers = np.asarray(scene.centers, dtype=np.float64).reshape(-1, 2)
        inflated = np.asarray(scene.inflated_radii, dtype=np.float64).reshape(-1)
        self._index: ObstacleIndex | None = None
        self._cx, self._cy = np.ascontiguousarray(centers[:, 0]), np.ascontiguousarray(centers[:, 1])
        self._r2 = inflated * inflated
        if len(inflated) > GRID_MIN:
            zones = np.asarray(scene.zone_radii(), dtype=np.float64)
            self._index = ObstacleIndex(centers, zones * (1.0 + _ZONE_SLACK) + _ZONE_SLACK, 0.0)
            # per cell (cells + 1, 3, C_max): the centres and squared inflated radii of the discs whose zone
            # may hold a point of it; padding (id -1) is a far-away disc of radius 0
            ids = self._index.table
            cx = np.append(self._cx, SENTINEL)[ids]
            cy = np.append(self._cy, SENTINEL)[ids]
            r2 = np.append(self._r2, 0.0)[ids]
            self._cells = np.ascontiguousarray(np.stack((cx, cy, r2), axis=1))

    def _free(self, px: NDArray[np.float64], py: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each point ``(px, py)`` ``(N,)`` lies outside every repulsion zone."""
        if self._index is None:
            if self._r2.size == 0:
                return np.ones(px.shape, dtype=bool)
            ex = px[:, None] - self._cx
            ey = py[:, None] - self._cy
            r2 = self._r2
        else:
            near = self._cells.take(self._index.cells(np.stack((px, py), axis=1)), axis=0)  # (N, 3, C_max)
            ex = px[:, None] - near[:, 0]
            ey = py[:, None] - near[:, 1]
            r2 = np.asarray(near[:, 2])
        # free_point's test, operation for operation: ex * ex + ey * ey - ro * ro < d blocks the point
        blocked = ex * ex + ey * ey - r2 < self.d
        return np.logical_not(np.logical_or.reduce(blocked, axis=1))

    def draw(self, rngs: Sequence[np.random.Generator], drawn: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
        """One start per generator, ``(len(rngs), 2)``: ``sample_start(rng, scene, arena)`` of each in turn.

        ``drawn`` ``(len(rngs),)``: the uniforms drawn from each generator are added to it.
        """
        n = len(rngs)
        out = np.empty((n, 2))
        todo = np.arange(n)
        tried = 0
        while todo.size:
            if tried >= MAX_POINTS:
                raise ValueError(
                    f"scene {self.scene.name!r}: no start outside the repulsion zones could be drawn in "
                    f"arena={((self.x0, self.y0), (self.x0 + self.wx, self.y0 + self.wy))} (shrunk by the margin)"
                )
            u = np.stack([rngs[i].random(BLOCK) for i in todo.tolist()])  # (rows, BLOCK): the next block each
            if drawn is not None:
                drawn[todo] += BLOCK
            per = min(BLOCK // 2, MAX_POINTS - tried)
            found = np.zeros(todo.size, dtype=bool)
            if self.fast is not None:
                part = np.empty((todo.size, 2))
                self._first_free(u, per, part, found)
                out[todo[found]] = part[found]
                tried += per
                todo = todo[~found]
                continue
            px = self.x0 + self.wx * u[:, 0::2]
            py = self.y0 + self.wy * u[:, 1::2]
            for a, b in ((0, min(FIRST_POINTS, per)), (min(FIRST_POINTS, per), per)):
                rows = np.flatnonzero(~found)
                if a >= b or rows.size == 0:
                    continue
                free = self._free(px[rows, a:b].ravel(), py[rows, a:b].ravel()).reshape(rows.size, b - a)
                hit = free.any(axis=1)
                first = np.argmax(free, axis=1) + a
                got = rows[hit]
                out[todo[got], 0] = px[got, first[hit]]
                out[todo[got], 1] = py[got, first[hit]]
                found[got] = True
            tried += per
            todo = todo[~found]
        return out

    def _first_free(self, u: NDArray[np.float64], per: int, out: NDArray[np.float64], found: NDArray[np.bool_]) -> None:
        """The first free point among the first ``per`` of each block (compiled; see :meth:`draw`)."""
        assert self.fast is not None
        if self._index is None:
            zones = np.zeros((0, 3, 0))
            origin, cell, nx, ny = np.zeros(2), 1.0, 0, 0
        else:
            zones = self._cells
            origin, cell, (nx, ny) = self._index.origin, self._index.cell, self._index.shape
        self.fast.first_free_points(
            u, per, self.x0, self.y0, self.wx, self.wy, self.d, self._cx, self._cy, self._r2, origin, cell, nx, ny,
            zones, out, found,
        )  # fmt: skip

    def draw_counted(self, rngs: list[np.random.Generator]) -> tuple[tuple[NDArray[np.float64]], NDArray[np.int64]]:
        """:meth:`draw` as a :data:`~rantzer_envs.envs.nav.row_stock.Drawer`: ``((starts,), uniforms drawn)``."""
        drawn = np.zeros(len(rngs), dtype=np.int64)
        return (self.draw(rngs, drawn),), drawn
