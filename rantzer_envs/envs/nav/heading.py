"""The heading of a RantzerNav robot that cannot move sideways: its step along the exact arc and its
observations in the robot's frame (docs/theory.md, "Robots that cannot move sideways").

One step of a unicycle (or a differential drive, mapped to it by :class:`rantzer_envs.core.kinematics.
Kinematics`): the held command ``(v, omega)`` moves the robot along the exact arc
(:func:`rantzer_envs.core.kinematics.unicycle_motion`) up to its first contact with a disc or a wall
(:func:`rantzer_envs.world.contact.arc_contact_time`), backed off by the contact skin along the arc, as the
holonomic step backs off along its segment. The observation of such a robot has the goal, the obstacle and
the wall offsets rotated into its frame (``x`` ahead, ``y`` to its left): what a real robot senses. Both
functions are vectorised over rows, so the single env (one row) and the batched env share them, and so does
``formation_v1`` (rows of robots): :func:`unicycle_hold_geometry` gives it the time each robot holds its arc,
:func:`rotate_pairs` its observations in the robots' frames.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.kinematics import rotate, unicycle_motion, unicycle_motion_trig_cols, wrap_angle
from rantzer_envs.envs.nav.layout import GOAL_SIZE, ROW, WALL_NAMES, WALL_ROW, NavObservationLayout
from rantzer_envs.world.contact import Discs, Geometry, arc_contact_time, sweep_arc_columns, sweep_arc_geometry
from rantzer_envs.world.pymunk_world import CONTACT_SKIN

FloatArray = NDArray[np.float64]


def unicycle_advance(
    state: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    dt: float,
    centers: FloatArray,
    rho: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    trig: FloatArray | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The states after one step of rows holding ``(v, omega)`` for ``dt``, and which rows collided.

    Parameters
    ----------
    state : array, shape (B, 3)
        ``(x, y, theta)``, clear of every disc and wall.
    v, omega : arrays, shape (B,)
        Forward speed and turn rate (already clipped and scaled).
    dt : float
        The step.
    centers, rho : arrays, shapes (M, 2) or (B, M, 2), and (M,) or (B, M)
        Candidate disc centres and contact distances (radius plus robot radius).
    lo, hi : arrays, shape (2,) or (B, 2)
        The box of the robot centre (the arena shrunk by the robot radius).

    Returns
    -------
    new_state : array, shape (B, 3)
        ``theta`` wrapped to ``[-pi, pi)``; a colliding row stops :data:`CONTACT_SKIN` (arc length) before
        its contact (never before its start).
    collided : bool array, shape (B,)

    ``trig`` ``(3, B)``: the rows' :func:`heading_trig` cache, holding the cosines and sines of ``state``'s
    headings (looked up), which the motion reads and updates to the new headings'
    (:func:`~rantzer_envs.core.kinematics.unicycle_motion_trig`); None: from ``theta``, nothing cached.
    """
    v = np.asarray(v, dtype=np.float64)
    omega = np.asarray(omega, dtype=np.float64)
    return _advance(state, v, omega, dt, arc_contact_time(state, v, omega, dt, centers, rho, lo, hi), trig)


def unicycle_advance_geometry(
    state: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    dt: float,
    geo: Geometry,
    discs: Discs,
    lo: FloatArray,
    hi: FloatArray,
    floor: float,
    trig: FloatArray | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """:func:`unicycle_advance` from the batched env's slot-major :class:`~rantzer_envs.world.contact.Discs`
    and their :class:`~rantzer_envs.world.contact.Geometry` at the rows' positions (only the discs within
    the arc's length are solved: :func:`rantzer_envs.world.contact.sweep_arc_geometry`); ``trig`` as there,
    the sweep reading its cosines and sines too."""
    cs = None if trig is None else (trig[1], trig[2])
    alpha = sweep_arc_geometry(state, v, omega, dt, geo, discs, lo, hi, floor, cs)
    return _advance(state, v, omega, dt, alpha * dt, trig)


def unicycle_move_geometry(
    q: FloatArray,
    theta: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    dt: float,
    geo: Geometry,
    discs: Discs,
    lo: FloatArray,
    hi: FloatArray,
    floor: float,
    trig: FloatArray,
    xy: FloatArray,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """:func:`unicycle_advance_geometry` of the rows at ``q`` ``(B, 2)`` of headings ``theta`` ``(B,)``, with their
    :func:`heading_trig` cache ``trig`` ``(3, B)``, the new positions written into ``xy`` ``(B, 2)``: the new
    headings ``(B,)`` (wrapped, a new array) and which rows collided; the same values, without a ``(B, 3)``
    state built and taken apart again (the batched env)."""
    x, y = q[:, 0], q[:, 1]
    alpha = sweep_arc_columns(x, y, theta, v, omega, dt, geo, discs, lo, hi, floor, (trig[1], trig[2]))
    held, collided = held_time(v, dt, alpha * dt)
    return _arc_rows(x, y, theta, v, omega, held, trig, xy), collided


def unicycle_hold_geometry(
    state: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    dt: float,
    geo: Geometry,
    discs: Discs,
    lo: FloatArray,
    hi: FloatArray,
    floor: float,
    trig: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The times ``(B,)`` each row holds its command in :func:`unicycle_advance_geometry` (``dt``, or the
    first contact backed off by the skin: :func:`held_time`) and which rows collided, without moving them:
    for a caller (the formation) that shortens the arcs further before it moves the rows. ``trig``: the
    cosines and sines ``(B,)`` of the rows' headings when known (:func:`heading_trig`)."""
    return held_time(v, dt, sweep_arc_geometry(state, v, omega, dt, geo, discs, lo, hi, floor, trig) * dt)


def held_time(v: FloatArray, dt: float, t: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The time ``(B,)`` a row holding the forward speed ``v`` moves when its first contact is at ``t``
    (``dt``: none): ``dt``, or ``t`` less the contact skin (arc length :data:`CONTACT_SKIN`, so ``CONTACT_SKIN /
    |v|`` in time, never below 0); and which rows collided (``t < dt``)."""
    collided = t < dt
    held = np.empty(t.shape)  # (ndarray methods: np.full's and np.flatnonzero's wrappers cost as a pass)
    held.fill(dt)
    hit = collided.nonzero()[0]
    if 0 < hit.size <= _FEW_HITS and v.dtype == np.float64:  # a few rows: on Python floats, step for step
        for i in hit.tolist():
            vi = abs(v.item(i))
            rest = t.item(i) - (CONTACT_SKIN / vi if vi > 0.0 else 0.0)
            held[i] = 0.0 if 0.0 > rest else rest  # np.maximum(0.0, rest), NaN kept
    elif hit.size:  # the back-off of the colliding rows only
        speed = np.abs(v[hit])
        back = np.where(speed > 0.0, CONTACT_SKIN / np.where(speed > 0.0, speed, 1.0), 0.0)
        held[hit] = np.maximum(0.0, t[hit] - back)
    return held, collided


#: At most this many colliding rows are backed off on Python floats (:func:`held_time`).
_FEW_HITS = 16


def _advance(
    state: FloatArray, v: FloatArray, omega: FloatArray, dt: float, t: FloatArray, trig: FloatArray | None
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Hold ``(v, omega)`` up to the contact time ``t`` ``(B,)`` (``dt``: none), backed off by the skin."""
    held, collided = held_time(v, dt, t)
    if trig is None:
        new = unicycle_motion(state, v, omega, held)
        new[:, 2] = wrap_angle(new[:, 2])
        return new, collided
    new = np.empty(state.shape)
    new[:, 2] = _arc_rows(state[:, 0], state[:, 1], state[:, 2], v, omega, held, trig, new)
    return new, collided


def _arc_rows(
    x: FloatArray,
    y: FloatArray,
    theta: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    held: FloatArray,
    trig: FloatArray,
    xy: FloatArray,
) -> FloatArray:
    """The arc of the states ``(x, y, theta)`` ``(B,)`` held for ``held`` (:func:`~rantzer_envs.core.kinematics.
    unicycle_motion_trig`, on their columns): the positions written into ``xy`` ``(B, 2)``, the cache ``trig``
    updated to the new headings, which are returned (wrapped)."""
    cs = (trig[1], trig[2])
    _, _, theta, _, _ = unicycle_motion_trig_cols(x, y, theta, *cs, v, omega, held, (xy[:, 0], xy[:, 1], None), cs)
    theta = wrap_angle(theta)
    trig[0] = theta
    return theta


def heading_trig(theta: FloatArray, trig: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The cosines and sines ``(B,)`` of the headings ``theta`` ``(B,)``, from the cache ``trig`` ``(3, B)``
    (the heading each row holds them for, its cosine, its sine; updated in place) where it holds a row's
    heading, else ``cos theta`` and ``sin theta`` (cached). A zero heading is always recomputed (``sin(-0.0)``
    keeps the sign). A step writes the new headings' cosines and sines by the angle-addition formulas
    (:func:`unicycle_advance`), so a heading's sine and cosine are evaluated once per episode, at its start.
    The compiled kernels' ``_heading_trig`` is the twin, row by row."""
    hit = np.equal(theta, trig[0])
    np.logical_and(hit, theta, out=hit)  # held and not zero
    if np.count_nonzero(hit) == hit.size:
        return trig[1], trig[2]
    miss = (~hit).nonzero()[0]
    if miss.size:
        th = theta[miss]
        trig[0, miss] = th
        trig[1, miss] = np.cos(th)
        trig[2, miss] = np.sin(th)
    return trig[1], trig[2]


def frame_templates(layout: NavObservationLayout) -> NDArray[np.float32]:
    """The three observation rows ``(3, size)`` (float32) :func:`frame_buffer` starts a robot's from: zeros,
    but the offsets ``(dx, dy)`` of the obstacle table's rows the rotated zeros of a heading of cosine ``c``
    and sine ``s`` (:func:`~rantzer_envs.world.sensing.rotated_zeros`, ``(c 0 + s 0, c 0 - s 0)``): row 0
    ``(+0, +0)`` (``c`` of sign bit clear), row 1 ``(+0, -0)`` (``c``'s set, ``s``'s clear), row 2 ``(-0, +0)``
    (both set)."""
    layout.require("table", "frame_templates")
    rows = np.zeros((3, layout.size), dtype=np.float32)
    first = GOAL_SIZE + ROW * np.arange(layout.max_obstacles)
    rows[1, first + 1] = -0.0
    rows[2, first] = -0.0
    return rows


def frame_buffer(templates: NDArray[np.float32], c: FloatArray, s: FloatArray) -> NDArray[np.float32]:
    """A new table observation buffer ``(B, size)`` (float32) for robots of headings of cosines ``c`` and sines
    ``s`` ``(B,)`` (finite): each row its :func:`frame_templates` row, chosen by the sign bits of ``c`` and
    ``s``, so the table's padding rows hold their rotated zeros before anything is sensed (zeros elsewhere)."""
    pick = np.left_shift(np.signbit(c).view(np.uint8), np.signbit(s).view(np.uint8))  # (c's bit) << (s's bit)
    return templates.take(pick, axis=0)


def to_robot_frame(
    obs: NDArray[np.floating], layout: NavObservationLayout, theta: FloatArray, pairs: NDArray[np.intp] | None = None
) -> None:
    """Rotate the offsets of table observations ``(B, size)`` in place by ``-theta`` ``(B,)``: the goal,
    every obstacle row's ``(dx, dy)`` and every wall row's ``(dx, dy)`` (radii and flags unchanged), each by
    :func:`rotate` in float64. ``pairs``: :func:`frame_pairs` of ``layout`` (computed when not given). The
    batched env rotates its offsets as it senses them (the same values); this is the whole table's rotation."""
    layout.require("table", "to_robot_frame")
    rotate_pairs(obs, frame_pairs(layout) if pairs is None else pairs, theta)


def rotate_pairs(
    obs: NDArray[np.floating],
    idx: NDArray[np.intp],
    theta: FloatArray,
    trig: tuple[FloatArray, FloatArray] | None = None,
) -> None:
    """Rotate the ``(dx, dy)`` pairs at the flat indices ``idx`` ``(P, 2)`` of observations ``obs`` ``(B, size)``
    in place by ``-theta`` ``(B,)`` (in float64): ``(c dx + s dy, c dy - s dx)``, the offsets in the frame of
    robots of heading ``theta`` (``x`` ahead, ``y`` to the left); ``trig``: ``(cos theta, sin theta)`` when
    known (:func:`heading_trig`)."""
    c, s = (np.cos(theta), np.sin(theta)) if trig is None else trig
    dx = obs[:, idx[:, 0]].astype(np.float64)
    dy = obs[:, idx[:, 1]].astype(np.float64)
    obs[:, idx[:, 0]], obs[:, idx[:, 1]] = rotate(c[:, None], s[:, None], dx, dy)


def frame_pairs(layout: NavObservationLayout) -> NDArray[np.intp]:
    """The flat indices ``(P, 2)`` of the ``(dx, dy)`` pairs :func:`to_robot_frame` rotates (goal, obstacle
    rows, wall rows), for :func:`to_robot_frame_row`."""
    layout.require("table", "frame_pairs")
    starts = [0] + [GOAL_SIZE + ROW * k for k in range(layout.max_obstacles)]
    if layout.walls:
        end = GOAL_SIZE + ROW * layout.max_obstacles
        starts += [end + WALL_ROW * w for w in range(len(WALL_NAMES))]
    first = np.array(starts, dtype=np.intp)
    return np.stack([first, first + 1], axis=1)


def to_robot_frame_xy(buf: list[float], firsts: list[int], theta: float, zeros: list[int] | tuple[()] = ()) -> None:
    """:func:`to_robot_frame` of one observation held as a list of floats, in place; ``firsts``: the first
    index of each pair (``frame_pairs(layout)[:, 0].tolist()``). The single env's twin.

    ``zeros``: the first indices of more pairs that hold ``(0.0, 0.0)`` (the table's padding rows), set to
    their rotation without the arithmetic: ``(c 0 + s 0, c 0 - s 0)`` is ``(+0, +0)`` unless ``c < 0``, where
    the signs of the zeros follow ``s``."""
    to_robot_frame_trig_xy(buf, firsts, math.cos(theta), math.sin(theta), zeros)


def to_robot_frame_trig_xy(
    buf: list[float], firsts: list[int], c: float, s: float, zeros: list[int] | tuple[()] = ()
) -> None:
    """:func:`to_robot_frame_xy` from the heading's cosine ``c`` and sine ``s`` (the single env's, carried from
    step to step by :func:`~rantzer_envs.core.kinematics.unicycle_motion_trig_xy`)."""
    for i in firsts:
        dx, dy = buf[i], buf[i + 1]
        buf[i] = c * dx + s * dy
        buf[i + 1] = c * dy - s * dx
    if zeros and c < 0.0:
        z0 = c * 0.0 + s * 0.0
        z1 = c * 0.0 - s * 0.0
        for i in zeros:
            buf[i] = z0
            buf[i + 1] = z1
