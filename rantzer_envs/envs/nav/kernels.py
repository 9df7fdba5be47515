"""Numpy kernels of the batched navigation env: exact swept-disc contact and the sensed obstacle table.

These are the batched twins of the pymunk world's swept query (:meth:`rantzer_envs.envs.world.World.sweep_static`)
and of the single env's sensing; ``tests/test_world.py`` and ``tests/envs/test_nav_vector.py`` check that
they agree. Obstacle arrays are **slot-major**, shape ``(M, B)`` (``M`` slots, ``B`` envs; ``mask`` marks
the used slots), so that reductions over obstacles are fast elementwise operations.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.envs.nav.row_sort import nearest_first

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class Obstacles(NamedTuple):
    """Slot-major obstacle table of ``B`` envs.

    Centres ``cx, cy``, inflated radii ``radius`` and their squares ``r2``, used ``mask``, all ``(M, B)``;
    arena corners ``lo, hi`` ``(B, 2)``; robot radius ``rho`` ``(B,)``.
    """

    cx: FloatArray
    cy: FloatArray
    radius: FloatArray
    r2: FloatArray
    mask: BoolArray
    lo: FloatArray
    hi: FloatArray
    rho: FloatArray


class Relative(NamedTuple):
    """Obstacle centres relative to the robots, ``ox, oy = q_o - q`` and ``d2 = |q_o - q|^2``, all ``(M, B)``.

    Computed once per position and shared by :func:`overlaps`, :func:`sense` and the next step's
    :func:`sweep_fraction`.
    """

    ox: FloatArray
    oy: FloatArray
    d2: FloatArray


def relative(q: FloatArray, obstacles: Obstacles) -> Relative:
    """:class:`Relative` geometry of robots at ``q`` ``(B, 2)``."""
    ox = obstacles.cx - q[:, 0]
    oy = obstacles.cy - q[:, 1]
    return Relative(ox, oy, ox * ox + oy * oy)


#: Relative slack of the candidate filter of :func:`sweep_fraction` (it only has to be conservative).
_CANDIDATE_SLACK = 1e-6
#: Absolute slack (squared length) of that filter, above the rounding of ``|m|^2 - R^2``.
_CANDIDATE_FLOOR = 1e-12


def sweep_fraction(q: FloatArray, delta: FloatArray, obstacles: Obstacles, rel: Relative | None = None) -> FloatArray:
    """First-contact fraction in ``[0, 1]`` of the motions ``q -> q + delta`` ``(B, 2)`` of the robot discs.

    The disc touches obstacle ``o`` (inflated radius ``R_o``) at the smallest root ``t`` of
    ``|m + t delta|^2 = R_o^2``, ``m = q - q_o``: with ``A = |delta|^2``, ``b = m . delta``,
    ``C = |m|^2 - R_o^2 > 0`` it is ``t = C / (-b + sqrt(b^2 - A C))`` (the cancellation-free root), a
    contact iff ``b < 0``, ``b^2 >= A C`` and ``t <= 1``. Only pairs with ``|m| <= R_o + |delta|`` (a
    necessary condition, tested as ``C <= L (L + 2 R_o)`` with slack) are solved. The wall ``x = x_max`` is
    met at ``t = (x_max - rho - x) / delta_x`` for ``delta_x > 0``, and likewise for the other three walls.

    Parameters
    ----------
    rel : Relative, optional
        The relative geometry at ``q`` if already known.

    Returns
    -------
    ndarray, shape (B,)
        1.0 where the whole motion is free.
    """
    ob = obstacles
    rel = relative(q, ob) if rel is None else rel
    dx = delta[:, 0]
    dy = delta[:, 1]
    a = dx * dx + dy * dy
    length = np.sqrt(a)
    c = rel.d2 - ob.r2
    reach = length * (length + 2.0 * ob.radius)
    slots, envs = np.nonzero(ob.mask & (c <= reach * (1.0 + _CANDIDATE_SLACK) + _CANDIDATE_FLOOR))
    alpha = np.ones(q.shape[0])
    if slots.size:
        disc_contacts(alpha, envs, c[slots, envs], rel.ox[slots, envs], rel.oy[slots, envs], dx, dy, a)
    return wall_contacts(alpha, q, delta, ob.lo + ob.rho[:, None], ob.hi - ob.rho[:, None])


def disc_contacts(
    alpha: FloatArray,
    envs: NDArray[np.intp],
    c: FloatArray,
    ox: FloatArray,
    oy: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    a: FloatArray,
) -> None:
    """Lower ``alpha`` ``(B,)`` in place to the first contact of candidate pairs (robot ``envs[j]``, a disc).

    Per pair: ``c = |m|^2 - R^2`` and the disc centre relative to the robot ``(ox, oy) = -m``; per robot:
    the motion ``(dx, dy)`` and ``a = |delta|^2`` (see :func:`sweep_fraction`).
    """
    bp = ox * dx[envs] + oy * dy[envs]  # = -b
    disc = bp * bp - a[envs] * c
    hit = (bp > 0.0) & (disc >= 0.0)
    if hit.any():
        t = c[hit] / (np.sqrt(disc[hit]) + bp[hit])
        np.minimum.at(alpha, envs[hit], t)


def wall_contacts(alpha: FloatArray, q: FloatArray, delta: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """``alpha`` ``(B,)`` lowered to where the robot centre, moving ``q -> q + delta``, meets the box
    ``[lo, hi]`` ``(B, 2)`` (the arena shrunk by the robot radius): ``t = (hi_x - x) / delta_x`` for
    ``delta_x > 0``, ``(lo_x - x) / delta_x`` for ``delta_x < 0``, and likewise in ``y``."""
    wall = np.where(delta > 0.0, hi, lo)
    wall -= q
    with np.errstate(over="ignore"):
        t = np.divide(wall, delta, out=np.full(q.shape, np.inf), where=delta != 0.0)
    return np.minimum(np.minimum(alpha, t[:, 0]), t[:, 1])


class Discs(NamedTuple):
    """Version 1: the candidate discs of ``B`` robots, slot-major ``(C, B)``: centres, inflated radii and
    their squares. Unused slots hold a far-away disc of radius 0 (:data:`~rantzer_envs.envs.nav.spatial.
    SENTINEL`), so no mask is needed: its surface is never within any range."""

    cx: FloatArray
    cy: FloatArray
    radius: FloatArray
    r2: FloatArray


class Geometry(NamedTuple):
    """Version 1: :class:`Discs` relative to the robots at ``q``, all ``(C, B)``: ``ox, oy = c_o - q``,
    ``d2 = |c_o - q|^2`` and the surface distance ``surface = |c_o - q| - R_o``.

    Computed once per position; the overlap test, the sensing and the next step's sweep all read it.
    """

    ox: FloatArray
    oy: FloatArray
    d2: FloatArray
    surface: FloatArray


def geometry(q: FloatArray, discs: Discs) -> Geometry:
    """:class:`Geometry` of robots at ``q`` ``(B, 2)``."""
    ox = discs.cx - q[:, 0]
    oy = discs.cy - q[:, 1]
    d2 = ox * ox
    d2 += oy * oy
    surface = np.sqrt(d2)
    surface -= discs.radius
    return Geometry(ox, oy, d2, surface)


def update_geometry(geo: Geometry, q: FloatArray, discs: Discs, rows: NDArray[np.intp]) -> None:
    """Recompute ``geo`` in place for the robots ``rows`` (moved or reset), at ``q[rows]``."""
    part = geometry(q[rows], Discs(*(a[:, rows] for a in discs)))
    for whole, new in zip(geo, part):
        whole[:, rows] = new


def sweep_geometry(
    q: FloatArray, delta: FloatArray, geo: Geometry, discs: Discs, lo: FloatArray, hi: FloatArray, floor: float
) -> FloatArray:
    """:func:`sweep_fraction` from the :class:`Geometry` at ``q``: the same first-contact fractions ``(B,)``.

    Only pairs whose surface lies within the motion's length (``|m| - R <= L``, necessary for a contact;
    with a relative slack and the absolute ``floor`` above the rounding of ``surface``) are solved. ``lo``,
    ``hi`` ``(B, 2)``: the arena shrunk by the robot radius.
    """
    dx = delta[:, 0]
    dy = delta[:, 1]
    a = dx * dx + dy * dy
    reach = np.sqrt(a)
    reach *= 1.0 + _CANDIDATE_SLACK
    reach += floor
    n = q.shape[0]
    pairs = np.flatnonzero(geo.surface <= reach)  # slot-major flat indices: slot * B + env
    alpha = np.ones(n)
    if pairs.size:
        c = geo.d2.ravel()[pairs] - discs.r2.ravel()[pairs]
        disc_contacts(alpha, pairs % n, c, geo.ox.ravel()[pairs], geo.oy.ravel()[pairs], dx, dy, a)
    return wall_contacts(alpha, q, delta, lo, hi)


def overlaps(q: FloatArray, obstacles: Obstacles, rel: Relative | None = None) -> BoolArray:
    """Whether each robot disc at ``q`` ``(B, 2)`` overlaps (or touches) an obstacle or a wall, ``(B,)``."""
    ob = obstacles
    rel = relative(q, ob) if rel is None else rel
    x = q[:, 0]
    y = q[:, 1]
    wall = np.minimum(np.minimum(x - ob.lo[:, 0], ob.hi[:, 0] - x), np.minimum(y - ob.lo[:, 1], ob.hi[:, 1] - y))
    return (wall - ob.rho <= 0.0) | np.logical_or.reduce(ob.mask & (rel.d2 <= ob.r2), axis=0)


def clearance(q: FloatArray, obstacles: Obstacles) -> FloatArray:
    """Distance ``(B,)`` from each robot disc at ``q`` ``(B, 2)`` to the nearest wall or used obstacle slot,
    ``min(wall - rho, |q - c_o| - R_o)`` (``<= 0``: touching or overlapping; the single env's rule)."""
    ob = obstacles
    x = q[:, 0]
    y = q[:, 1]
    wall = np.minimum(np.minimum(x - ob.lo[:, 0], ob.hi[:, 0] - x), np.minimum(y - ob.lo[:, 1], ob.hi[:, 1] - y))
    ox = ob.cx - x
    oy = ob.cy - y
    surface = np.where(ob.mask, np.sqrt(ox * ox + oy * oy) - ob.radius, np.inf)
    return np.minimum(wall - ob.rho, surface.min(axis=0, initial=np.inf))


class Sensed(NamedTuple):
    """What the robots sense at their positions."""

    obs: NDArray[np.float32]  #: (B, 2 + 4K) observations
    distance: FloatArray  #: (B,) goal distance
    clearance: FloatArray  #: (B,) distance of each disc to the nearest surface


def sense(
    q: FloatArray,
    goal: FloatArray,
    obstacles: Obstacles,
    sensing_range: float,
    layout: NavObservationLayout,
    rel: Relative | None = None,
) -> Sensed:
    """Version 0 sensing: observations (encoded by ``layout``), goal distance and clearance at ``q`` ``(B, 2)``.

    Rows are the obstacles with centre distance ``<= sensing_range``, nearest first (ties by slot index),
    ``[dx, dy, R, 1]``, then zero rows up to ``K = layout.max_obstacles`` (requires ``M <= K``).
    """
    ob = obstacles
    x = q[:, 0]
    y = q[:, 1]
    n = q.shape[0]
    m = ob.cx.shape[0]
    wall = np.minimum(np.minimum(x - ob.lo[:, 0], ob.hi[:, 0] - x), np.minimum(y - ob.lo[:, 1], ob.hi[:, 1] - y))
    wall = wall - ob.rho
    ox, oy, d2 = relative(q, ob) if rel is None else rel
    surface = np.where(ob.mask, np.sqrt(d2) - ob.radius, np.inf)
    clearance = np.minimum(wall, surface.min(axis=0, initial=np.inf))
    gx = goal[:, 0] - x
    gy = goal[:, 1] - y
    k = layout.max_obstacles
    table = np.zeros((n, k, 4))
    if m:
        sensed = ob.mask & (d2 <= sensing_range * sensing_range)
        count = np.add.reduce(sensed, axis=0, dtype=np.int64)
        fields = (ox, oy, ob.radius)
        one = np.flatnonzero(count == 1)
        if one.size:  # a single sensed obstacle: it is row 0, no sorting needed
            flat = np.argmax(sensed[:, one], axis=0) * n + one
            for col, field in enumerate(fields):
                table[one, 0, col] = field.ravel()[flat]
            table[one, 0, 3] = 1.0
        many = np.flatnonzero(count > 1)
        if many.size:  # env-major copies (envs, M) of those envs: gathers within a row are local
            sub = np.ascontiguousarray(sensed[:, many].T)
            order = nearest_first(np.where(sub, np.ascontiguousarray(d2[:, many].T), np.inf))
            valid = sub.ravel()[order]
            for col, field in enumerate(fields):
                table[many, :m, col] = np.where(valid, np.ascontiguousarray(field[:, many].T).ravel()[order], 0.0)
            table[many, :m, 3] = valid
    obs = layout.encode(np.stack((gx, gy), axis=1), table[:, :, 0:2], table[:, :, 2], table[:, :, 3] > 0.5)
    return Sensed(obs, np.sqrt(gx * gx + gy * gy), clearance)
