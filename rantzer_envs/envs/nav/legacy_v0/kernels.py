"""RantzerNav-v0's batched kernels (frozen): the dense obstacle table of ``RantzerNav-v0`` and its swept contact.

Every obstacle of the scene is in the table (``M <= K``), sensed when its **centre** is within the sensing
range. Obstacle arrays are **slot-major**, shape ``(M, B)`` (``M`` slots, ``B`` envs; ``mask`` marks the used
slots). The swept contact and the wall clearance are the shared ones (:mod:`~rantzer_envs.world.contact`,
:mod:`~rantzer_envs.world.walls`); ``tests/envs/test_nav_v0_fixture.py`` pins the rollouts.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.envs.nav.vector_motion import Sensed
from rantzer_envs.envs.nav.vector_rows import Obstacles
from rantzer_envs.world.contact import _CANDIDATE_FLOOR, _CANDIDATE_SLACK, disc_contacts, offsets, wall_contacts
from rantzer_envs.world.row_sort import nearest_first
from rantzer_envs.world.walls import wall_clearance

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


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
    return Relative(*offsets(q, obstacles.cx, obstacles.cy))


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


def overlaps(q: FloatArray, obstacles: Obstacles, rel: Relative | None = None) -> BoolArray:
    """Whether each robot disc at ``q`` ``(B, 2)`` overlaps (or touches) an obstacle or a wall, ``(B,)``."""
    ob = obstacles
    rel = relative(q, ob) if rel is None else rel
    x = q[:, 0]
    y = q[:, 1]
    wall = wall_clearance(x, y, ob.lo[:, 0], ob.lo[:, 1], ob.hi[:, 0], ob.hi[:, 1], ob.rho, np)
    return (wall <= 0.0) | np.logical_or.reduce(ob.mask & (rel.d2 <= ob.r2), axis=0)


def clearance(q: FloatArray, obstacles: Obstacles) -> FloatArray:
    """Distance ``(B,)`` from each robot disc at ``q`` ``(B, 2)`` to the nearest wall or used obstacle slot,
    ``min(wall - rho, |q - c_o| - R_o)`` (``<= 0``: touching or overlapping; the single env's rule)."""
    ob = obstacles
    x = q[:, 0]
    y = q[:, 1]
    wall = wall_clearance(x, y, ob.lo[:, 0], ob.lo[:, 1], ob.hi[:, 0], ob.hi[:, 1], ob.rho, np)
    surface = np.where(ob.mask, np.sqrt(offsets(q, ob.cx, ob.cy)[2]) - ob.radius, np.inf)
    return np.minimum(wall, surface.min(axis=0, initial=np.inf))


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
    wall = wall_clearance(x, y, ob.lo[:, 0], ob.lo[:, 1], ob.hi[:, 0], ob.hi[:, 1], ob.rho, np)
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
