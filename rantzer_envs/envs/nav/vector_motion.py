"""The step of the batched RantzerNav after the action: collision backend, auto-reset, sensing.

:class:`NumpyStep` is the stepper :class:`~rantzer_envs.envs.nav.vector.RantzerNavVectorEnv` owns on numpy (or
its compiled twin :class:`~rantzer_envs.envs.nav.vector_fast.CompiledStep`), acting on the env's rows
(:class:`~rantzer_envs.envs.nav.vector_rows.NavRows`). It sweeps each robot against its candidate discs with
:func:`~rantzer_envs.world.contact.sweep_geometry` (the exact circle sweep, the batched twin of the single env's
pymunk query), backs off from the contact, resets the rows that ended at the last step, then computes the
geometry at the final positions once: the overlap test, the sensing
(:func:`~rantzer_envs.world.sensing.sense_geometry`) and the next step's sweep read it.
(``RantzerNav-v0`` has its own step: :mod:`rantzer_envs.envs.nav.legacy_v0.vector`.)"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.nav import pipeline
from rantzer_envs.envs.nav.heading import (
    frame_buffer,
    frame_templates,
    heading_trig,
    rotate,
    unicycle_move_geometry,
)
from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.envs.nav.vector_rows import NavRows
from rantzer_envs.world.contact import geometry, sweep_geometry, update_geometry
from rantzer_envs.world.lidar import lidar, ray_angles
from rantzer_envs.world.sensing import sense_geometry
from rantzer_envs.world.walls import wall_clearance, wall_rows, wall_rows_frame

BoolArray = NDArray[np.bool_]


def checked_actions(actions: Any, n: int) -> NDArray[np.float64]:
    """The actions of ``n`` rows as a new float64 ``(n, 2)`` array; a ``ValueError`` for another shape or a row
    that is not finite."""
    a = np.array(actions, dtype=np.float64)
    if a.shape != (n, 2):
        raise ValueError(f"actions: must have shape ({n}, 2), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
        raise ValueError(f"actions: rows {bad[:10].tolist()} are not finite (NaN or inf)")
    return a


def rows_outcome(
    config: Any,
    pdist_prev: NDArray[np.float64],
    pdist: NDArray[np.float64],
    distance: NDArray[np.float64],
    collided: NDArray[np.bool_],
    resetting: NDArray[np.bool_],
    steps: NDArray[np.int64],
    max_episode_steps: int | None,
) -> tuple[
    dict[str, NDArray[np.float64]], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]
]:
    """The step rules of :mod:`~rantzer_envs.envs.nav.pipeline` for ``B`` rows (both batched envs, v0 and v1):
    the reward terms, reward, success, termination and truncation; the rows that auto-reset this step
    (``resetting``) score nothing and end nothing, and ``collided`` is cleared for them (in place)."""
    keep = ~resetting
    collided &= keep
    success, terminated = pipeline.outcome(distance, config.goal_tolerance, collided)
    success &= keep
    terminated &= keep
    terms = pipeline.reward_terms(config.reward_weights, pdist_prev, pdist, success, collided)
    terms["progress"] = np.where(keep, terms["progress"], 0.0)
    terms["time"] = np.where(keep, terms["time"], 0.0)
    reward = pipeline.total_reward(terms)
    if max_episode_steps is not None:
        truncated = (steps >= max_episode_steps) & keep
    else:
        truncated = np.zeros(keep.shape[0], dtype=bool)
    return terms, reward, success, terminated, truncated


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


class NumpyStep:
    """The batched step on the numpy kernels (see the module docstring): what the env's ``step`` runs after it
    checked the actions, on the rows' state ``rows``.

    Parameters
    ----------
    rows : NavRows
        The env's rows (positions, obstacle storage, scenes, resets), read and written.
    layout : NavObservationLayout
        The observation layout.
    max_episode_steps : int or None
        Truncation after that many steps.
    """

    def __init__(self, rows: NavRows, layout: NavObservationLayout, max_episode_steps: int | None) -> None:
        self.rows = rows
        self.layout = layout
        self.config = rows.config
        self.max_episode_steps = max_episode_steps
        self._angles = ray_angles(rows.config.num_rays)
        #: a unicycle's table observations start from these rows (the padding's rotated zeros: frame_buffer)
        table_frame = layout.mode == "table" and rows._kin is not None
        self._frame_rows = frame_templates(layout) if table_frame else None

    def step(self, actions: Any) -> StepParts:
        """One step of every row with ``actions`` ``(B, 2)`` (checked: finite, shape)."""
        r = self.rows
        a = checked_actions(actions, r.num_envs)
        if r._kin is not None:
            new, collided, resetting, s = self.move_arc(r._q, self.command(a))
        else:
            ax, ay = pipeline.saturate(a[:, 0], a[:, 1], np)
            dx, dy = pipeline.displacement(ax, ay, r._step_len)
            new, collided, resetting, s = self.move(r._q, np.stack((dx, dy), axis=1))
        pdist = r._progress_distance(new, s.distance)
        terms, reward, success, terminated, truncated = rows_outcome(
            self.config, r._pdist, pdist, s.distance, collided, resetting, r._steps, self.max_episode_steps
        )
        started = np.flatnonzero(resetting)
        return StepParts(
            s.obs, reward, terminated, truncated, terms, success, collided, s.distance, pdist, s.clearance, started
        )

    def command(self, a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A unicycle's (or diff drive's) commands ``(v, omega)`` ``(B,)`` of the actions ``(B, 2)`` (checked
        finite), within the acceleration limits of the rows' last commands, which are updated."""
        r = self.rows
        kin = r._kin
        assert kin is not None
        limited = kin.accel_max is not None or kin.alpha_max is not None
        previous = (r._command[:, 0], r._command[:, 1]) if limited else None
        v, omega = kin.command(a, previous, self.config.dt)
        r._command[:, 0] = v
        r._command[:, 1] = omega
        return v, omega

    def move_arc(self, q: NDArray[np.float64], command: tuple[NDArray[np.float64], NDArray[np.float64]]) -> Any:
        """:meth:`move` of a unicycle holding ``command`` ``(v, omega)`` along the exact arc from ``(q,
        theta)`` (:func:`~rantzer_envs.envs.nav.heading.unicycle_move_geometry`): the headings move with it
        (a row that would end inside keeps its new heading and its old position, as the single env)."""
        r = self.rows
        n = q.shape[0]
        trig = r._trig[:, :n]  # the headings' cosines and sines, carried to the new headings (a view)
        heading_trig(r._theta, trig)
        new = np.empty((n, 2))
        r._theta, collided = unicycle_move_geometry(
            q,
            r._theta,
            command[0],
            command[1],
            self.config.dt,
            r._geo,
            r._discs,
            r._inner_lo,
            r._inner_hi,
            r._sweep_floor,
            trig,
            new,
        )
        return self._settle(q, new, collided)

    def move(self, q: NDArray[np.float64], delta: NDArray[np.float64]) -> Any:
        """Collide against the candidates at ``q``, auto-reset, then find the geometry at the final
        positions once (rows whose disc would end inside stay put), which the sensing and the next step's
        sweep share."""
        r = self.rows
        alpha = sweep_geometry(q, delta, r._geo, r._discs, r._inner_lo, r._inner_hi, r._sweep_floor)
        new, collided = self._back_off(q, delta, alpha)
        return self._settle(q, new, collided)

    def _settle(self, q: NDArray[np.float64], new: NDArray[np.float64], collided: NDArray[np.bool_]) -> Any:
        """The rest of :meth:`move` after the motion to ``new`` (``collided``): auto-reset, stay put, sense."""
        r = self.rows
        resetting = r._autoreset
        r._q = new
        r._steps += 1
        if resetting.any():  # NEXT_STEP autoreset: these rows start a new episode instead (at a free start)
            r._reset_rows(np.flatnonzero(resetting))
        discs = r._discs
        if r._slots_of is not None:
            r._slots_of.update(new)  # in place: the sweep above was the last reader of the old candidates
        geo = geometry(new, discs)
        wall = self._wall_clearance(new)
        inside = np.minimum(wall, np.minimum.reduce(geo.surface, axis=0, initial=np.inf)) <= 0.0
        inside &= ~resetting
        if inside.any():  # never end inside: those rows stay put (as the single env does)
            rows = np.flatnonzero(inside)
            new[rows] = q[rows]
            collided |= inside
            wall[rows] = self._wall_clearance(new[rows], rows)
            if r._slots_of is not None:
                r._slots_of.update(new[rows], rows)
            update_geometry(geo, new, discs, rows)
        r._discs, r._geo = discs, geo
        return new, collided, resetting, self.sense(new, wall)

    def _wall_clearance(self, q: NDArray[np.float64], rows: Any = slice(None)) -> NDArray[np.float64]:
        ob = self.rows._ob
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

    def sense(self, q: NDArray[np.float64], wall: NDArray[np.float64] | None = None) -> Sensed:
        """The sensing at ``q`` from the rows' geometry there (``wall``: the wall clearance at ``q``): the K
        nearest in range, the walls in range (or the lidar)."""
        r = self.rows
        ob = r._ob
        n = q.shape[0]
        geo = r._geo
        table = self.layout.mode == "table"
        k = self.config.max_obstacles if table else 1
        # every row holds the same kind of scene (a switch resets them all): one zone parameter, one radius
        d = float(r._d[0])
        rows = None
        cs = None
        frame = table and r._kin is not None
        if frame:  # the goal offset's columns (the rotation and the distance read them)
            gx = r._goal[:, 0] - q[:, 0]
            gy = r._goal[:, 1] - q[:, 1]
        else:
            goal = r._goal - q
            gx, gy = goal[:, 0], goal[:, 1]
        if table:  # sensed straight into the float32 observations (each value rounded once, as the single env)
            if frame:  # a unicycle's in its frame: every offset rotated in float64 before it is written
                assert self._frame_rows is not None
                cs = c, s = heading_trig(r._theta, r._trig[:, :n])
                buf = frame_buffer(self._frame_rows, c, s)  # the padding rows' rotated zeros written
                goal_view, rows, walls = self.layout.table_views(buf)
                goal_view[:, 0], goal_view[:, 1] = rotate(c, s, gx, gy)
            else:
                buf = np.zeros((n, self.layout.size), dtype=np.float32)
                goal_view, rows, walls = self.layout.table_views(buf)
                goal_view[:] = goal
        t = sense_geometry(
            q, geo.ox, geo.oy, geo.d2, geo.surface, r._discs.radius, k, r.sensing_range, d, table, rows, cs, frame
        )
        r._count = t.count
        if wall is None:
            wall = self._wall_clearance(q)
        clear = np.minimum(np.minimum(wall, t.clearance), r.sensing_range)
        if table:
            if frame:  # the wall rows in float64, rotated, then rounded once
                wall_rows_frame(q, ob.lo, ob.hi, r.sensing_range, float(ob.rho[0]), c, s, walls)
            else:
                wall_rows(q, ob.lo, ob.hi, r.sensing_range, float(ob.rho[0]), walls)
            obs = buf
        else:
            obs = self.layout.encode(goal, lidar=self._lidar(q))
        return Sensed(obs, np.sqrt(gx * gx + gy * gy), clear)

    def _lidar(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        r = self.rows
        ob = r._ob
        has = np.ones(q.shape[0], dtype=bool)
        if r._lidar_index is None:
            cx, cy, raw, mask = ob.cx.T, ob.cy.T, r._raw.T, ob.mask.T
        else:
            g = r._lidar_index.gather(q)
            cx, cy, raw, mask = g.cx, g.cy, g.radius, g.mask
        return lidar(q, cx, cy, raw, mask, ob.lo, ob.hi, has, self._angles, r.lidar_range)
