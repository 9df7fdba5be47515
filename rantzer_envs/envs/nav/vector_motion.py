"""The step of the batched RantzerNav after the action: collision backend, auto-reset, sensing.

Part of :class:`~rantzer_envs.envs.nav.vector.RantzerNavVectorEnv` (a base class of it). It sweeps
each robot against its candidate discs with :func:`~rantzer_envs.world.contact.sweep_geometry` (the
exact circle sweep, the batched twin of the single env's pymunk query), backs off from the contact, resets
the rows that ended at the last step, then computes the geometry at the final positions once: the overlap
test, the sensing (:func:`~rantzer_envs.world.sensing.sense_geometry`) and the next step's sweep read it.
(``RantzerNav-v0`` has its own step: :mod:`rantzer_envs.envs.nav.legacy_v0.vector`.)
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.nav import pipeline
from rantzer_envs.envs.nav.vector_rows import NavRows
from rantzer_envs.world.contact import geometry, sweep_geometry, update_geometry
from rantzer_envs.world.lidar import lidar
from rantzer_envs.world.sensing import sense_geometry
from rantzer_envs.world.walls import wall_clearance, wall_rows


class Sensed(NamedTuple):
    """What the robots sense at their positions."""

    obs: NDArray[np.float32]  #: (B, D) observations
    distance: NDArray[np.float64]  #: (B,) goal distance
    clearance: NDArray[np.float64]  #: (B,) distance of each disc to the nearest surface


class StepParts(NamedTuple):
    """What a batched step computed, numpy or compiled; ``RantzerNavVectorEnv.step`` keeps the state and builds
    the infos from it."""

    obs: NDArray[np.float32]
    reward: NDArray[np.float64]
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    terms: dict[str, NDArray[np.float64]]
    success: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    distance: NDArray[np.float64]  #: goal distance at the new positions
    progress_distance: NDArray[np.float64]  #: the progress term's distance there
    clearance: NDArray[np.float64]
    started: NDArray[np.intp]  #: the rows auto-reset by this step


class NavMotion(NavRows):
    """Collision, auto-reset and sensing of the batched env (see the module docstring)."""

    def _move_local(self, q: NDArray[np.float64], delta: NDArray[np.float64]) -> Any:
        """Collide against the candidates at ``q``, auto-reset, then find the geometry at the final
        positions once (rows whose disc would end inside stay put), which the sensing and the next step's
        sweep share."""
        alpha = sweep_geometry(q, delta, self._geo, self._discs, self._inner_lo, self._inner_hi, self._sweep_floor)
        new, collided = self._back_off(q, delta, alpha)
        resetting = self._autoreset
        self._q = new
        self._steps += 1
        if resetting.any():  # NEXT_STEP autoreset: these rows start a new episode instead (at a free start)
            self._reset_rows(np.flatnonzero(resetting))
        discs = self._discs
        if self._slots_of is not None:
            self._slots_of.update(new)  # in place: the sweep above was the last reader of the old candidates
        geo = geometry(new, discs)
        wall = self._wall_clearance(new)
        inside = np.minimum(wall, np.minimum.reduce(geo.surface, axis=0, initial=np.inf)) <= 0.0
        inside &= ~resetting
        if inside.any():  # never end inside: those rows stay put (as the single env does)
            rows = np.flatnonzero(inside)
            new[rows] = q[rows]
            collided |= inside
            wall[rows] = self._wall_clearance(new[rows], rows)
            if self._slots_of is not None:
                self._slots_of.update(new[rows], rows)
            update_geometry(geo, new, discs, rows)
        self._discs, self._geo = discs, geo
        return new, collided, resetting, self._sense_local(new, wall)

    def _wall_clearance(self, q: NDArray[np.float64], rows: Any = slice(None)) -> NDArray[np.float64]:
        ob = self._ob
        lo, hi = ob.lo[rows], ob.hi[rows]
        return wall_clearance(q[:, 0], q[:, 1], lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1], ob.rho[rows], np)

    def _back_off(
        self, q: NDArray[np.float64], delta: NDArray[np.float64], alpha: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """The positions after the motions stopped at ``alpha`` (backed off from the contact), and the
        collided rows."""
        collided = alpha < 1.0
        new = q + delta
        if collided.any():  # those rows move the backed-off fraction (frac = 1 elsewhere: q + delta exactly)
            rows = np.flatnonzero(collided)
            d = delta[rows]
            frac = pipeline.back_off(alpha[rows], d[:, 0], d[:, 1], np)
            new[rows] = q[rows] + frac[:, None] * d
        return new, collided

    def _sense_local(self, q: NDArray[np.float64], wall: NDArray[np.float64] | None = None) -> Sensed:
        """The sensing at ``q`` from the geometry there (``wall``: the wall clearance at ``q``): the K
        nearest in range, the walls in range (or the lidar)."""
        ob = self._ob
        n = q.shape[0]
        geo = self._geo
        table = self.layout.mode == "table"
        k = self.config.max_obstacles if table else 1
        # every row holds the same kind of scene (a switch resets them all): one zone parameter, one radius
        d = float(self._d[0])
        goal = self._goal - q
        rows = None
        if table:  # sensed straight into the float32 observations (each value rounded once, as the single env)
            buf = np.zeros((n, self.layout.size), dtype=np.float32)
            goal_view, rows, walls = self.layout.table_views(buf)
            goal_view[:] = goal
        t = sense_geometry(
            q, geo.ox, geo.oy, geo.d2, geo.surface, self._discs.radius, k, self.sensing_range, d, table, rows
        )
        self._count = t.count
        if wall is None:
            wall = self._wall_clearance(q)
        clear = np.minimum(np.minimum(wall, t.clearance), self.sensing_range)
        if table:
            wall_rows(q, ob.lo, ob.hi, self.sensing_range, float(ob.rho[0]), walls)
            obs = buf
        else:
            obs = self.layout.encode(goal, lidar=self._lidar(q))
        return Sensed(obs, np.sqrt(goal[:, 0] * goal[:, 0] + goal[:, 1] * goal[:, 1]), clear)

    def _lidar(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        ob = self._ob
        has = np.ones(q.shape[0], dtype=bool)
        if self._lidar_index is None:
            cx, cy, raw, mask = ob.cx.T, ob.cy.T, self._raw.T, ob.mask.T
        else:
            g = self._lidar_index.gather(q)
            cx, cy, raw, mask = g.cx, g.cy, g.radius, g.mask
        return lidar(q, cx, cy, raw, mask, ob.lo, ob.hi, has, self._angles, self.lidar_range)
