"""Numpy kernels of the batched navigation env: exact swept-disc contact and the sensed obstacle table.

These are the batched twins of the pymunk world's swept query (:meth:`rantzer_envs.world.World.sweep_static`)
and of the single env's sensing; ``tests/test_world.py`` and ``tests/envs/test_nav_vector.py`` check that
they agree. Obstacle arrays are **slot-major**, shape ``(M, B)`` (``M`` slots, ``B`` envs; ``mask`` marks
the used slots), so that reductions over obstacles are fast elementwise operations.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class Obstacles(NamedTuple):
    """Slot-major obstacle table of ``B`` envs: centres ``cx, cy``, inflated radii ``R``, used ``mask``, all
    ``(M, B)``; arena corners ``lo, hi`` ``(B, 2)``; robot radius ``rho`` ``(B,)``."""

    cx: FloatArray
    cy: FloatArray
    radius: FloatArray
    mask: BoolArray
    lo: FloatArray
    hi: FloatArray
    rho: FloatArray


def sweep_fraction(q: FloatArray, delta: FloatArray, obstacles: Obstacles) -> FloatArray:
    """First-contact fraction in ``[0, 1]`` of the motions ``q -> q + delta`` ``(B, 2)`` of the robot discs.

    The disc touches obstacle ``o`` (inflated radius ``R_o``) at the smallest root ``t`` of
    ``|m + t delta|^2 = R_o^2``, ``m = q - q_o``: with ``A = |delta|^2``, ``b = m . delta``,
    ``C = |m|^2 - R_o^2 > 0`` it is ``t = C / (-b + sqrt(b^2 - A C))`` (the cancellation-free root), a
    contact iff ``b < 0``, ``b^2 >= A C`` and ``t <= 1``. The wall ``x = x_max`` is met at
    ``t = (x_max - rho - x) / delta_x`` for ``delta_x > 0``, and likewise for the other three walls.

    Returns
    -------
    ndarray, shape (B,)
        1.0 where the whole motion is free.
    """
    ob = obstacles
    x = q[:, 0]
    y = q[:, 1]
    dx = delta[:, 0]
    dy = delta[:, 1]
    mx = x - ob.cx
    my = y - ob.cy
    a = dx * dx + dy * dy
    b = mx * dx + my * dy
    c = mx * mx + my * my - ob.radius * ob.radius
    disc = b * b - a * c
    hit = ob.mask & (b < 0.0) & (disc >= 0.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where(hit, c / (np.sqrt(np.where(hit, disc, 0.0)) - b), np.inf)
        alpha = np.minimum(t.min(axis=0, initial=np.inf), 1.0)
        for pos, d, k in ((x, dx, 0), (y, dy, 1)):
            t_hi = np.where(d > 0.0, (ob.hi[:, k] - ob.rho - pos) / d, np.inf)
            t_lo = np.where(d < 0.0, (ob.lo[:, k] + ob.rho - pos) / d, np.inf)
            alpha = np.minimum(alpha, np.minimum(t_hi, t_lo))
    return alpha


def overlaps(q: FloatArray, obstacles: Obstacles) -> BoolArray:
    """Whether each robot disc at ``q`` ``(B, 2)`` overlaps (or touches) an obstacle or a wall, ``(B,)``."""
    ob = obstacles
    x = q[:, 0]
    y = q[:, 1]
    wall = np.minimum(
        np.minimum(x - ob.lo[:, 0], ob.hi[:, 0] - x), np.minimum(y - ob.lo[:, 1], ob.hi[:, 1] - y)
    )
    ox = ob.cx - x
    oy = ob.cy - y
    hit = ob.mask & (ox * ox + oy * oy <= ob.radius * ob.radius)
    return (wall - ob.rho <= 0.0) | np.logical_or.reduce(hit, axis=0)


class Sensed(NamedTuple):
    """What the robots sense at their positions."""

    obs: NDArray[np.float32]  #: (B, 2 + 4K) observations
    distance: FloatArray  #: (B,) goal distance
    clearance: FloatArray  #: (B,) distance of each disc to the nearest surface


def _nearest_first(key: FloatArray) -> NDArray[np.intp]:
    """Per env, the slots sorted by ``key`` ``(B, M)`` (ties by slot index), as flat indices into ``(B, M)``.

    A stable argsort of ``(B, 8)`` rows is slow in numpy; instead the slot index is packed into the lowest
    mantissa bits of the (non-negative) float key, whose bit pattern sorts like the float, and the packed
    integers are sorted. Envs where truncating those bits reordered distinct keys are re-sorted exactly.
    """
    n, m = key.shape
    bits = max(1, (m - 1).bit_length())
    low = np.uint64((1 << bits) - 1)
    packed = (key.view(np.uint64) & ~low) | np.arange(m, dtype=np.uint64)
    order = (np.sort(packed, axis=1) & low).astype(np.intp)
    flat = order + (np.arange(n) * m)[:, None]
    ks = key.ravel()[flat]
    if m > 1 and (ks[:, 1:] < ks[:, :-1]).any():
        bad = np.flatnonzero(np.any(ks[:, 1:] < ks[:, :-1], axis=1))
        flat[bad] = np.argsort(key[bad], axis=1, kind="stable") + (bad * m)[:, None]
    return flat


def sense(
    q: FloatArray,
    goal: FloatArray,
    obstacles: Obstacles,
    sensing_range: float,
    max_obstacles: int,
) -> Sensed:
    """Observation table, goal distance and clearance at ``q`` ``(B, 2)``, goal ``(B, 2)``.

    Rows are the obstacles with centre distance ``<= sensing_range``, nearest first (ties by slot index),
    ``[dx, dy, R, 1]``, then zero rows up to ``max_obstacles`` (requires ``M <= max_obstacles``).
    """
    ob = obstacles
    x = q[:, 0]
    y = q[:, 1]
    n = q.shape[0]
    m = ob.cx.shape[0]
    wall = np.minimum(
        np.minimum(x - ob.lo[:, 0], ob.hi[:, 0] - x), np.minimum(y - ob.lo[:, 1], ob.hi[:, 1] - y)
    )
    wall = wall - ob.rho
    ox = ob.cx - x
    oy = ob.cy - y
    d2 = ox * ox + oy * oy
    surface = np.where(ob.mask, np.sqrt(d2) - ob.radius, np.inf)
    clearance = np.minimum(wall, surface.min(axis=0, initial=np.inf))
    gx = goal[:, 0] - x
    gy = goal[:, 1] - y
    obs = np.zeros((n, 2 + 4 * max_obstacles), dtype=np.float32)
    obs[:, 0] = gx
    obs[:, 1] = gy
    if m:
        # Env-major copies (B, M): gathers within a row are local in memory, hence fast.
        sensed = np.ascontiguousarray((ob.mask & (d2 <= sensing_range * sensing_range)).T)
        flat = _nearest_first(np.where(sensed, np.ascontiguousarray(d2.T), np.inf))
        valid = sensed.ravel()[flat]
        table = np.empty((n, m, 4), dtype=np.float32)
        for col, field in enumerate((ox, oy, ob.radius)):
            table[..., col] = np.where(valid, np.ascontiguousarray(field.T).ravel()[flat], 0.0)
        table[..., 3] = valid
        obs[:, 2 : 2 + 4 * m] = table.reshape(n, 4 * m)
    return Sensed(obs, np.sqrt(gx * gx + gy * gy), clearance)
