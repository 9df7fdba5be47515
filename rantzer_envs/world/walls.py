"""The arena walls of a robot disc: its clearance to them and the four sensed wall rows.

An arena ``[lo, hi]`` has four walls, in the order ``x = lo_x``, ``x = hi_x``, ``y = lo_y``, ``y = hi_y``. A
robot disc (centre ``q``, radius ``rho``) has the clearance ``min(x - lo_x, hi_x - x, y - lo_y, hi_y - y) - rho``
to them (``<= 0``: touching). It senses wall ``w`` as the offset from ``q`` to the nearest point of the wall
segment, masked when the disc is farther than the sensing range ``s`` from it or the scene has no arena.

Each rule has a batched form (arrays ``(B, ...)``) and a scalar form on Python floats for the single env's
step (:func:`wall_clearance` serves both through its namespace ``xp``); ``tests/envs/test_nav_sensing.py``
checks that they agree.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.kinematics import rotate

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Arena = tuple[tuple[float, float], tuple[float, float]]


def wall_clearance(x: Any, y: Any, x0: Any, y0: Any, x1: Any, y1: Any, rho: Any, xp: Any) -> Any:
    """Distance from the robot disc at ``(x, y)`` (radius ``rho``) to the walls of the arena ``[x0, x1] x
    [y0, y1]`` (``<= 0``: touching; negative outside). Floats with ``xp`` =
    :data:`~rantzer_envs.world.scalar.SCALAR`, or arrays of any shape with ``xp = numpy``."""
    return xp.minimum(xp.minimum(x - x0, x1 - x), xp.minimum(y - y0, y1 - y)) - rho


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
    rows = wall_rows(q, lo, hi, sensing_range, robot_radius)
    rows[~has_arena] = 0.0
    return rows[:, :, 0:2], rows[:, :, 2] > 0.5


def wall_rows(
    q: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    sensing_range: float,
    robot_radius: float | FloatArray = 0.0,
    out: FloatArray | None = None,
) -> FloatArray:
    """:func:`sense_walls` of robots that all have an arena, as rows ``(dx, dy, valid)`` ``(B, 4, 3)``
    (written into ``out`` when given: zeros, e.g. a view of a zeroed observation buffer)."""
    n = q.shape[0]
    rows = np.zeros((n, 4, 3)) if out is None else out
    flat = rows.reshape(n, 12)  # columns: (dx, dy, valid) of x = lo_x, x = hi_x, y = lo_y, y = hi_y
    if isinstance(robot_radius, float):  # one radius for every robot (the envs' case): a scalar broadcasts fast
        rho: float | FloatArray = robot_radius
        radii = np.full((1, 1), robot_radius)
    else:
        radii = np.asarray(robot_radius, dtype=np.float64).reshape(-1, 1)
        rho = float(radii[0, 0]) if radii.size and bool(np.all(radii == radii[0, 0])) else radii
    a = lo - q  # normal offsets to the walls x = lo_x (column 0) and y = lo_y (column 1)
    b = hi - q
    # a robot inside the arena meets each wall straight across: the tangential offset is exactly 0, and
    # |a| is the general sqrt(a * a + 0 * 0) of sense_walls_xy (sqrt of a rounded square is exact in binary64
    # away from underflow, and there both are far inside any range)
    ma = np.abs(a)
    ma -= rho
    ma = ma <= sensing_range
    mb = np.abs(b)
    mb -= rho
    mb = mb <= sensing_range
    flat[:, 0:8:7] = np.where(ma, a, 0.0)
    flat[:, 3:11:7] = np.where(mb, b, 0.0)
    flat[:, 2:9:6] = ma
    flat[:, 5:12:6] = mb
    outside = np.zeros(0, dtype=np.intp)
    if a.size and (a.max() > 0.0 or b.min() < 0.0):
        off = (a > 0.0) | (b < 0.0)
        outside = np.flatnonzero(off[:, 0] | off[:, 1])
    if outside.size:  # outside the arena (not reached by the envs' robots): the nearest points of the segments
        qo = q[outside]
        near = np.clip(qo, lo[outside], hi[outside]) - qo  # (px, py)
        w = np.stack((a[outside, 0], near[:, 1], b[outside, 0], near[:, 1]), axis=1)
        w = np.concatenate((w, np.stack((near[:, 0], a[outside, 1], near[:, 0], b[outside, 1]), axis=1)), axis=1)
        sq = w * w
        rho_o = rho if isinstance(rho, float) else radii[outside if radii.shape[0] == n else slice(None)]
        dist = np.sqrt(sq[:, 0::2] + sq[:, 1::2]) - rho_o
        mask = dist <= sensing_range
        part = np.zeros((outside.size, 4, 3))
        part[:, :, 0:2] = np.where(mask[:, :, None], w.reshape(-1, 4, 2), 0.0)
        part[:, :, 2] = mask
        rows[outside] = part
    return rows


def wall_rows_frame(
    q: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    sensing_range: float,
    robot_radius: float,
    c: FloatArray,
    s: FloatArray,
    out: Any,
) -> None:
    """:func:`wall_rows` of robots of headings of cosines ``c`` and sines ``s`` ``(B,)``, their offsets in the
    robots' frames (:func:`~rantzer_envs.core.kinematics.rotate` in float64: ``(c dx + s dy, c dy - s dx)``),
    written into ``out`` ``(B, 4, 3)`` (zeros, e.g. a view of a float32 observation buffer: rounded once).

    A robot inside the arena meets each wall straight across: the tangential offset of the walls ``x = lo_x``
    and ``x = hi_x`` is ``dy = +0``, that of the other two ``dx = +0``, so the rotation of each is two products
    and a sum with ``s dy = s 0`` or ``c dx = c 0`` (the same values, column by column); a robot outside
    takes the whole rotation of :func:`wall_rows`' rows."""
    a = lo - q
    b = hi - q
    if a.size and (a.max() > 0.0 or b.min() < 0.0):  # outside the arena (not reached by the envs' robots)
        w64 = wall_rows(q, lo, hi, sensing_range, robot_radius)
        out[:, :, 0], out[:, :, 1] = rotate(c[:, None], s[:, None], w64[:, :, 0], w64[:, :, 1])
        out[:, :, 2] = w64[:, :, 2]
        return
    ma = np.abs(a)
    ma -= robot_radius
    ma = ma <= sensing_range
    mb = np.abs(b)
    mb -= robot_radius
    mb = mb <= sensing_range
    na = np.where(ma, a, 0.0)
    nb = np.where(mb, b, 0.0)
    cz = c * 0.0
    sz = s * 0.0
    for w, (m, n) in enumerate(((ma, na), (mb, nb))):  # x = lo_x, x = hi_x (w), y = lo_y, y = hi_y (w + 2)
        nx, ny = n[:, 0], n[:, 1]
        t = c * nx
        t += sz
        out[:, w, 0] = t
        t = s * nx
        np.subtract(cz, t, out=t)
        out[:, w, 1] = t
        t = s * ny
        np.add(cz, t, out=t)
        out[:, w + 2, 0] = t
        t = c * ny
        t -= sz
        out[:, w + 2, 1] = t
        out[:, w, 2] = m[:, 0]
        out[:, w + 2, 2] = m[:, 1]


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
