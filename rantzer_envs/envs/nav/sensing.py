"""Local sensing of RantzerNav: the ``K`` nearest obstacles within the sensing range, and the arena walls.

A robot at ``q`` senses obstacle ``o`` (centre ``c_o``, radius ``R_o`` inflated by the robot radius) when its
surface lies within the sensing range ``s``: ``|q - c_o| - R_o <= s``. The table holds the ``K`` nearest of
them by that surface distance, nearest first (ties by candidate column, i.e. by obstacle id for the sorted
lists of :class:`~rantzer_envs.envs.nav.spatial.ObstacleIndex`). Dropping the farthest ones when more than
``K`` are in range is allowed only while every obstacle with active repulsion, ``beta_o = |q - c_o|^2 - R_o^2
< d``, is kept (the controller needs every active zone, docs/theory.md, "The repulsive profile"); otherwise
the functions raise a ``ValueError`` naming ``K``, the count and the position.

The walls of an arena ``[lo, hi]`` are sensed as the offset from ``q`` to the nearest point of each of the
four walls (order: ``x = lo_x``, ``x = hi_x``, ``y = lo_y``, ``y = hi_y``), masked when the robot disc is
farther than ``s`` from it or the scene has no arena.

Each kernel has a batched form (arrays ``(B, ...)``) and a scalar ``*_xy`` form on Python floats for the
single env's step, where a numpy call costs as much as the whole sensing; ``tests/envs/test_nav_sensing.py``
checks that the two agree and match a brute-force reference.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]
Arena = tuple[tuple[float, float], tuple[float, float]]

_SIGN = np.uint64(1 << 63)


@dataclass(frozen=True, slots=True)
class Sensed:
    """The sensed obstacle table of ``B`` robots, nearest first."""

    offset: FloatArray  #: (B, K, 2) ``q_o - q``, zero where masked
    radius: FloatArray  #: (B, K) ``R_o``, zero where masked
    mask: BoolArray  #: (B, K) sensed
    count: IntArray  #: (B,) obstacles in range before truncation to ``K``
    clearance: FloatArray  #: (B,) smallest ``|q - c_o| - R_o`` of the obstacles in range (inf if none)


def check_k(k: object) -> int:
    """``K`` as an int, or ``ValueError`` (the table needs at least one row)."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"max_obstacles={k!r}: must be an integer >= 1")
    return int(k)


def too_many_active(k: int, count: int, active: int, x: float, y: float) -> ValueError:
    """The error when the active repulsion zones at ``(x, y)`` need more than ``K`` table rows."""
    return ValueError(
        f"max_obstacles={k}: {count} obstacles are within the sensing range at q=({x:.6g}, {y:.6g}) and "
        f"{active} of them have active repulsion (beta < d); every active one must be sensed, so "
        f"max_obstacles must be >= {active} there"
    )


def nearest_first(key: FloatArray) -> NDArray[np.intp]:
    """Flat indices into ``key.ravel()`` sorting each row of ``key`` ``(B, C)`` ascending, ties by column.

    The same order as a stable ``argsort`` along the rows, which is slow in numpy for short rows; instead
    the column index is packed into the lowest mantissa bits of the (non-negative) float keys, whose bit
    patterns sort like the floats, and the integers are sorted. Rows where dropping those bits reordered
    distinct keys, and inputs with negative keys, are sorted by ``argsort`` exactly.
    """
    n, c = key.shape
    base = (np.arange(n) * c)[:, None]
    if c <= 1:
        return np.broadcast_to(base, (n, c)).astype(np.intp)
    if key.min() < 0.0:
        return np.argsort(key, axis=1, kind="stable") + base
    bits = (c - 1).bit_length()
    low = np.uint64((1 << bits) - 1)
    packed = (np.ascontiguousarray(key, dtype=np.float64).view(np.uint64) & ~low) | np.arange(c, dtype=np.uint64)
    flat = ((np.sort(packed, axis=1) & low) + base.astype(np.uint64)).view(np.int64)
    ks = key.ravel()[flat]
    bad = ks[:, 1:] < ks[:, :-1]
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        flat[rows] = np.argsort(key[rows], axis=1, kind="stable") + base[rows]
    return flat


def sense_table(
    q: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    radius: FloatArray,
    mask: BoolArray,
    k: int,
    sensing_range: float,
    d: float,
) -> Sensed:
    """The ``K`` nearest obstacles within ``sensing_range`` of robots at ``q`` ``(B, 2)``, nearest first.

    Parameters
    ----------
    q : array, shape (B, 2)
        Robot positions.
    cx, cy, radius : arrays, shape (B, C)
        Candidate obstacles of each robot (centres, radii inflated by the robot radius), e.g. gathered by
        :meth:`~rantzer_envs.envs.nav.spatial.ObstacleIndex.gather`, or every obstacle of a small scene.
    mask : array, shape (B, C)
        Valid candidates.
    k : int
        ``K``, rows of the table.
    sensing_range : float
        ``s``: an obstacle is in range when ``|q - c_o| - R_o <= s``.
    d : float
        The repulsion zone parameter: ``beta_o < d`` is active and must be kept (an array ``(B, 1)`` of one
        value per row broadcasts too).

    Raises
    ------
    ValueError
        More than ``K`` in range at some robot and an active one among those beyond the ``K`` nearest.
    """
    k = check_k(k)
    n, c = cx.shape
    if not (cx.flags.c_contiguous and cy.flags.c_contiguous and radius.flags.c_contiguous and mask.flags.c_contiguous):
        # e.g. transposed slot-major tables: row-major copies keep every later gather a flat index
        cx, cy, radius = np.ascontiguousarray(cx), np.ascontiguousarray(cy), np.ascontiguousarray(radius)
        mask = np.ascontiguousarray(mask)
    if c == 0:
        return Sensed(
            np.zeros((n, k, 2)), np.zeros((n, k)), np.zeros((n, k), bool), np.zeros(n, np.int64), np.full(n, np.inf)
        )
    ox = cx - q[:, 0:1]
    oy = cy - q[:, 1:2]
    d2 = ox * ox + oy * oy
    surface = np.sqrt(d2) - radius
    valid = mask & (surface <= sensing_range)
    # row sums as a matrix product: numpy's reductions along short rows cost ~10x more
    count = (valid.astype(np.float64) @ np.ones(c)).astype(np.int64)
    key = np.where(valid, surface, np.inf)
    flat = nearest_first(key)
    if c > k and int(count.max()) > k:
        _check_dropped(q, flat[:, k:], valid, d2 - radius * radius < d, k, count)
    top = flat[:, :k]
    w = top.shape[1]  # < k when there are fewer candidates than table rows: the rest stays zero
    ks = key.ravel()[top]
    offset = np.zeros((n, k, 2))
    rad = np.zeros((n, k))
    sensed = np.zeros((n, k), dtype=bool)
    keep = np.less(ks, np.inf, out=sensed[:, :w])
    np.copyto(offset[:, :w, 0], ox.ravel()[top], where=keep)
    np.copyto(offset[:, :w, 1], oy.ravel()[top], where=keep)
    np.copyto(rad[:, :w], radius.ravel()[top], where=keep)
    return Sensed(offset, rad, sensed, count, ks[:, 0])


def _check_dropped(
    q: FloatArray, dropped: NDArray[np.intp], valid: BoolArray, active: BoolArray, k: int, count: IntArray
) -> None:
    """Raise :func:`too_many_active` for the first robot whose dropped columns hold an active obstacle."""
    lost = (valid & active).ravel()[dropped].any(axis=1)
    if lost.any():
        b = int(np.flatnonzero(lost)[0])
        n_active = int(np.sum(valid[b] & active[b]))
        raise too_many_active(k, int(count[b]), n_active, float(q[b, 0]), float(q[b, 1]))


def sense_table_xy(
    x: float, y: float, obstacles: Iterable[tuple[float, float, float]], k: int, sensing_range: float, d: float
) -> tuple[list[tuple[float, float, float]], int, float]:
    """:func:`sense_table` of one robot at ``(x, y)`` on plain floats.

    ``obstacles`` are candidate ``(cx, cy, R)`` (inflated radii), in the order that breaks ties. Returns the
    sensed rows ``(dx, dy, R)`` nearest first (at most ``K``), the count in range before truncation, and the
    clearance (smallest ``|q - c| - R`` of the obstacles in range, inf if none).
    """
    rows: list[tuple[float, int, float, float, float]] = []
    sqrt = math.sqrt
    j = 0
    for cx, cy, r in obstacles:
        ox = cx - x
        oy = cy - y
        surface = sqrt(ox * ox + oy * oy) - r
        if surface <= sensing_range:
            rows.append((surface, j, ox, oy, r))
        j += 1
    count = len(rows)
    if count == 0:
        return [], 0, math.inf
    if count == 1:
        row = rows[0]
        return [(row[2], row[3], row[4])], 1, row[0]
    rows.sort()
    if count > k:
        active = [row[2] * row[2] + row[3] * row[3] - row[4] * row[4] < d for row in rows]
        if any(active[k:]):
            raise too_many_active(k, count, sum(active), x, y)
        del rows[k:]
    return [(row[2], row[3], row[4]) for row in rows], count, rows[0][0]


def sense_walls(
    q: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    has_arena: BoolArray,
    sensing_range: float,
    robot_radius: float | FloatArray = 0.0,
) -> tuple[FloatArray, BoolArray]:
    """Offsets ``(B, 4, 2)`` from ``q`` ``(B, 2)`` to the nearest point of each wall, and their mask ``(B, 4)``.

    Walls of the arena ``[lo, hi]`` (``(B, 2)`` each) in the order ``x = lo_x, x = hi_x, y = lo_y, y = hi_y``;
    a wall is sensed when the robot disc (radius ``robot_radius``, a float or ``(B,)``) is within
    ``sensing_range`` of it and ``has_arena`` ``(B,)``. Masked offsets are zero.
    """
    n = q.shape[0]
    x = q[:, 0]
    y = q[:, 1]
    px = np.clip(x, lo[:, 0], hi[:, 0]) - x  # offset along a horizontal wall to its nearest point
    py = np.clip(y, lo[:, 1], hi[:, 1]) - y
    wx = np.empty((n, 4))
    wy = np.empty((n, 4))
    np.subtract(lo[:, 0], x, out=wx[:, 0])
    np.subtract(hi[:, 0], x, out=wx[:, 1])
    wx[:, 2] = px
    wx[:, 3] = px
    wy[:, 0] = py
    wy[:, 1] = py
    np.subtract(lo[:, 1], y, out=wy[:, 2])
    np.subtract(hi[:, 1], y, out=wy[:, 3])
    rho = np.asarray(robot_radius, dtype=np.float64).reshape(-1, 1)
    mask = np.sqrt(wx * wx + wy * wy) - rho <= sensing_range
    mask &= has_arena[:, None]
    offset = np.zeros((n, 4, 2))
    np.copyto(offset[:, :, 0], wx, where=mask)
    np.copyto(offset[:, :, 1], wy, where=mask)
    return offset, mask


def sense_walls_xy(
    x: float, y: float, arena: Arena | None, sensing_range: float, robot_radius: float = 0.0
) -> tuple[list[float], list[bool]]:
    """:func:`sense_walls` of one robot on plain floats: ``([dx0, dy0, ..., dx3, dy3], [mask0, ..., mask3])``."""
    if arena is None:
        return [0.0] * 8, [False] * 4
    (x0, y0), (x1, y1) = arena
    # clamp without the builtins min/max (each costs about as much as the rest of a wall)
    px = (x0 if x < x0 else x1 if x > x1 else x) - x
    py = (y0 if y < y0 else y1 if y > y1 else y) - y
    a = x0 - x
    b = x1 - x
    c = y0 - y
    e = y1 - y
    sqrt = math.sqrt
    m0 = sqrt(a * a + py * py) - robot_radius <= sensing_range
    m1 = sqrt(b * b + py * py) - robot_radius <= sensing_range
    m2 = sqrt(px * px + c * c) - robot_radius <= sensing_range
    m3 = sqrt(px * px + e * e) - robot_radius <= sensing_range
    offsets = [
        a if m0 else 0.0,
        py if m0 else 0.0,
        b if m1 else 0.0,
        py if m1 else 0.0,
        px if m2 else 0.0,
        c if m2 else 0.0,
        px if m3 else 0.0,
        e if m3 else 0.0,
    ]
    return offsets, [m0, m1, m2, m3]
