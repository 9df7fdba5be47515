"""Obstacle-table sensing: the ``K`` nearest obstacles within the sensing range of a robot, nearest first.

A robot at ``q`` senses obstacle ``o`` (centre ``c_o``, radius ``R_o`` inflated by the robot radius) when its
surface lies within the sensing range ``s``: ``|q - c_o| - R_o <= s``. The table holds the ``K`` nearest of
them by that surface distance, nearest first (ties by candidate column, i.e. by obstacle id for the sorted
lists of :class:`~rantzer_envs.scenes.spatial.ObstacleIndex`). Dropping the farthest ones when more than
``K`` are in range is allowed only while every obstacle with active repulsion, ``beta_o = |q - c_o|^2 - R_o^2
< d``, is kept (the controller needs every active zone, docs/theory.md, "The repulsive profile"); otherwise
the functions raise a ``ValueError`` naming ``K``, the count and the position.

The walls are sensed by :mod:`~rantzer_envs.world.walls`.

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

from rantzer_envs.core.kinematics import rotate
from rantzer_envs.validation import as_int
from rantzer_envs.world.row_sort import first_columns
from rantzer_envs.world.walls import sense_walls_xy

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class Sensed:
    """The sensed obstacle table of ``B`` robots, nearest first."""

    rows: FloatArray  #: (B, K, 4) table rows ``(dx, dy, R, valid)``, zero where masked
    count: IntArray  #: (B,) obstacles in range before truncation to ``K``
    clearance: FloatArray  #: (B,) smallest ``|q - c_o| - R_o`` of the obstacles in range (inf if none)

    @property
    def offset(self) -> FloatArray:
        """(B, K, 2) ``q_o - q``, zero where masked."""
        return self.rows[:, :, 0:2]

    @property
    def radius(self) -> FloatArray:
        """(B, K) ``R_o``, zero where masked."""
        return self.rows[:, :, 2]

    @property
    def mask(self) -> BoolArray:
        """(B, K) sensed."""
        return self.rows[:, :, 3] > 0.5


def check_k(k: object) -> int:
    """``K`` as an int, or ``ValueError`` (the table needs at least one row)."""
    return as_int(k, "max_obstacles", minimum=1)


def too_many_active(k: int, count: int, active: int, x: float, y: float) -> ValueError:
    """The error when the active repulsion zones at ``(x, y)`` need more than ``K`` table rows."""
    return ValueError(
        f"max_obstacles={k}: {count} obstacles are within the sensing range at q=({x:.6g}, {y:.6g}) and "
        f"{active} of them have active repulsion (beta < d); every active one must be sensed, so "
        f"max_obstacles must be >= {active} there"
    )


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
        :meth:`~rantzer_envs.scenes.spatial.ObstacleIndex.gather`, or every obstacle of a small scene.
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

    Notes
    -----
    The batched env calls :func:`sense_geometry` on the slot-major geometry it already holds; this is the
    same computation from candidate tables.
    """
    k = check_k(k)
    # slot-major (C, B) copies: the layout of the batched env, whose rows are fast to reduce over
    ox = np.ascontiguousarray((cx - q[:, 0:1]).T)
    oy = np.ascontiguousarray((cy - q[:, 1:2]).T)
    d2 = ox * ox + oy * oy
    rad = np.ascontiguousarray(radius.T, dtype=np.float64)
    surface = np.sqrt(d2) - rad
    surface[~np.ascontiguousarray(mask.T)] = np.inf
    d_slot = np.asarray(d, dtype=np.float64).reshape(1, -1) if np.ndim(d) else d  # (B, 1) -> (1, B)
    return sense_geometry(q, ox, oy, d2, surface, rad, k, sensing_range, d_slot)


def sense_geometry(
    q: FloatArray,
    ox: FloatArray,
    oy: FloatArray,
    d2: FloatArray,
    surface: FloatArray,
    radius: FloatArray,
    k: int,
    sensing_range: float,
    d: float | FloatArray,
    table: bool = True,
    out: FloatArray | None = None,
    frame: tuple[FloatArray, FloatArray] | None = None,
    padded: bool = False,
) -> Sensed:
    """:func:`sense_table` from the slot-major relative geometry of ``C`` candidates of ``B`` robots.

    Parameters
    ----------
    q : array, shape (B, 2)
        Robot positions (named in the error of too many active zones).
    ox, oy, d2, surface, radius : arrays, shape (C, B), C-contiguous
        ``c_o - q``, ``|c_o - q|^2``, the surface distance ``|c_o - q| - R_o`` (``inf`` or any value above
        the range for padding candidates) and ``R_o``.
    k, sensing_range
        As :func:`sense_table`.
    d : float or array, shape (B,) or (1, B)
        The repulsion zone parameter (one value per robot broadcasts along the candidates).
    table : bool
        False: only ``count`` and ``clearance`` (the table fields stay zero; lidar observations).
    out : array, shape (B, K, 4), optional
        Zeros to write the table rows ``(dx, dy, R, valid)`` into (e.g. a view of a float32 observation
        buffer: the values are rounded once, when written); the returned offsets and radii are views of it.
    frame : pair of arrays, shape (B,), optional
        The cosines and sines of the robots' headings: the table's offsets ``(dx, dy)`` in each robot's frame
        (:func:`~rantzer_envs.core.kinematics.rotate`, in float64, only the sensed ones, before they are
        written), its padding rows the rotated zeros (whose signs follow the heading).
    padded : bool
        ``out`` holds the rotated zeros of ``frame`` in every row's offsets already (and zeros in its other
        fields, e.g. :func:`~rantzer_envs.envs.nav.heading.frame_buffer`): the padding rows are not written.
    """
    c, n = surface.shape
    rows_out = np.zeros((n, k, 4)) if out is None else out
    pad = None if frame is None or padded else rotated_zeros(*frame)
    if c == 0:
        if pad is not None and table:
            _pad(rows_out, pad, slice(None))
        return _table(rows_out, np.zeros(n, np.int64), np.full(n, np.inf))
    valid = surface <= sensing_range
    if c < 256:  # a byte per robot: summing bytes is several times faster than the int64 reduction
        count = np.add.reduce(valid.view(np.uint8), axis=0, dtype=np.uint8).astype(np.int64)
    else:
        count = np.add.reduce(valid, axis=0, dtype=np.int64)
    nearest = np.minimum.reduce(surface, axis=0)
    clearance = np.where(nearest <= sensing_range, nearest, np.inf)
    if not table:
        return _table(rows_out, count, clearance)
    fx, fy, fr = ox.ravel(), oy.ravel(), radius.ravel()  # slot-major flat: candidate j of robot b is j * B + b
    rows = np.flatnonzero(count > 1)
    dense = 2 * rows.size > n  # most robots sense several: sort every row, write the table rows in place
    w = min(c, k)  # < k when there are fewer candidates than table rows: the rest stays zero (or padding)
    later = None  # the robots sensing one obstacle, rotated with those sensing several (one pass)
    if dense:
        rows = np.arange(n)
        if pad is not None and w < k:
            _pad(rows_out, pad, slice(w, k))
    else:
        if pad is not None:
            _pad(rows_out, pad, slice(None))
        one = np.flatnonzero(count == 1)
        if one.size:  # one obstacle in range: it is row 0, found without sorting (the first valid slot)
            flat = np.argmax(valid.T[one], axis=1) * n + one  # argmax: the first True
            gx, gy = fx[flat], fy[flat]
            if frame is not None and rows.size:
                later = (one, gx, gy, fr[flat])
            else:
                if frame is not None:
                    gx, gy = rotate(frame[0][one], frame[1][one], gx, gy)
                _first_row(rows_out, one, gx, gy, fr[flat])
        if rows.size == 0:
            return _table(rows_out, count, clearance)
    # env-major (rows, C) keys of the robots that sense several: the sort runs along those rows (those out of
    # range sort after those in range, so the first count[b] sorted columns of robot b are the ones in range)
    key = np.ascontiguousarray(surface.T) if dense else surface.T[rows]
    n_rows = count[rows]
    cols = first_columns(key, n_rows)
    if c > k:
        over = np.flatnonzero(n_rows > k)
        if over.size:
            r = rows[over]
            d_r = np.asarray(d)[..., r] if np.ndim(d) else d
            active = (d2[:, r] - radius[:, r] * radius[:, r] < d_r).T
            _check_dropped(q[r], cols[over, k:], key[over] <= sensing_range, active, k, count[r])
    keep = np.arange(w) < n_rows[:, None]
    flat = cols[:, :w] * n
    flat += rows[:, None]
    dest = rows_out[:, :w] if dense else np.empty((rows.size, w, 4))
    gx = np.where(keep, fx.take(flat), 0.0)
    gy = np.where(keep, fy.take(flat), 0.0)
    if frame is not None:  # rotated as they are, so the padding rows' zeros become the rotated zeros
        each = rows.repeat(w)  # each robot's cosine and sine repeated along its row (a broadcast costs more)
        vx, vy = gx.ravel(), gy.ravel()
        if later is not None:  # the robots sensing one obstacle first, in the same rotation
            each, vx, vy = (np.concatenate((a, b)) for a, b in ((later[0], each), (later[1], vx), (later[2], vy)))
        vx, vy = rotate(frame[0].take(each), frame[1].take(each), vx, vy)
        if later is not None:
            m = later[0].size
            _first_row(rows_out, later[0], vx[:m], vy[:m], later[3])
            vx, vy = vx[m:], vy[m:]
        gx, gy = vx.reshape(gx.shape), vy.reshape(gy.shape)
    np.copyto(dest[:, :, 0], gx)
    np.copyto(dest[:, :, 1], gy)
    np.copyto(dest[:, :, 2], np.where(keep, fr.take(flat), 0.0))
    dest[:, :, 3] = keep
    if not dense:
        rows_out[rows, :w] = dest
    return _table(rows_out, count, clearance)


def _first_row(rows: FloatArray, which: NDArray[np.intp], dx: FloatArray, dy: FloatArray, r: FloatArray) -> None:
    """The table rows ``which`` sense one obstacle: its row ``(dx, dy, R, 1)`` is their first."""
    rows[which, 0, 0] = dx
    rows[which, 0, 1] = dy
    rows[which, 0, 2] = r
    rows[which, 0, 3] = 1.0


def rotated_zeros(c: FloatArray, s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The offset ``(0, 0)`` in the frames of headings of cosines ``c`` and sines ``s`` ``(B,)``: the
    :func:`~rantzer_envs.core.kinematics.rotate` of zeros, ``(c 0 + s 0, c 0 - s 0)`` (signed zeros)."""
    cz = c * 0.0
    sz = s * 0.0
    return cz + sz, np.subtract(cz, sz, out=cz)


def _pad(rows: FloatArray, pad: tuple[FloatArray, FloatArray], cols: slice) -> None:
    """The padding rows' offsets ``pad`` ``(B,)`` each written into the table columns ``cols`` of ``rows``."""
    rows[:, cols, 0] = pad[0][:, None]
    rows[:, cols, 1] = pad[1][:, None]


def _table(rows: FloatArray, count: IntArray, clearance: FloatArray) -> Sensed:
    return Sensed(rows, count, clearance)


def _check_dropped(
    q: FloatArray, dropped: IntArray, valid: BoolArray, active: BoolArray, k: int, count: IntArray
) -> None:
    """Raise :func:`too_many_active` for the first robot whose dropped columns hold an active obstacle
    (all arrays env-major, one row per robot)."""
    lost = np.take_along_axis(valid & active, dropped, axis=1).any(axis=1)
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
    rows, count = _nearest_rows(x, y, obstacles, k, sensing_range, d)
    if count == 0:
        return [], 0, math.inf
    return [(row[2], row[3], row[4]) for row in rows], count, rows[0][0]


def _nearest_rows(
    x: float, y: float, obstacles: Iterable[tuple[float, float, float]], k: int, sensing_range: float, d: float
) -> tuple[list[tuple[float, int, float, float, float]], int]:
    """The rows ``(surface, index, dx, dy, R)`` of the obstacles in range, nearest first, at most ``K``.

    Returns them with the count in range before truncation; raises :func:`too_many_active` when a dropped
    row has active repulsion (``beta < d``).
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
    if count > 1:
        rows.sort()
        if count > k:
            active = [row[2] * row[2] + row[3] * row[3] - row[4] * row[4] < d for row in rows]
            if any(active[k:]):
                raise too_many_active(k, count, sum(active), x, y)
            del rows[k:]
    return rows, count


def sense_local_xy(
    buf: list[float],
    x: float,
    y: float,
    obstacles: Iterable[tuple[float, float, float]],
    k: int,
    sensing_range: float,
    d: float,
    arena: tuple[tuple[float, float], tuple[float, float]],
    robot_radius: float,
) -> tuple[int, float]:
    """One robot's table-mode sensing on plain floats, appended to ``buf`` in the observation's order.

    Appends the ``K`` obstacle rows ``(dx, dy, R, valid)`` of :func:`sense_table_xy` (zero rows after the
    sensed ones) and the four wall rows ``(dx, dy, valid)`` of :func:`sense_walls_xy` (the column orders of
    :data:`~rantzer_envs.envs.nav.layout.OBSTACLE_COLUMNS` and ``WALL_COLUMNS``). Returns the count in
    range before truncation and the clearance ``min(wall clearance, nearest surface, sensing_range)``
    (:func:`~rantzer_envs.world.walls.wall_clearance` of the robot disc). The single env's step: one
    call instead of three, which is most of what it costs; so the wall clearance and the wall rows of a robot
    inside the arena are inlined here (a call costs as much as either: the scalar twins of
    :mod:`~rantzer_envs.world.walls`, kept equal to them by ``tests/envs/test_nav_sensing.py``).
    """
    sqrt = math.sqrt
    rows, count = _nearest_rows(x, y, obstacles, k, sensing_range, d)
    clear = sensing_range
    if count:
        if rows[0][0] < clear:
            clear = rows[0][0]
        for _, _, ox, oy, r in rows:
            buf += (ox, oy, r, 1.0)
    buf += _ZERO_ROWS[k - len(rows)] if k - len(rows) < len(_ZERO_ROWS) else [0.0] * (4 * (k - len(rows)))
    (x0, y0), (x1, y1) = arena
    a = x0 - x
    b = x1 - x
    c = y0 - y
    e = y1 - y
    # the wall clearance min(x - x0, x1 - x, y - y0, y1 - y) - rho (negation is exact)
    wall = -a
    if b < wall:
        wall = b
    if -c < wall:
        wall = -c
    if e < wall:
        wall = e
    wall -= robot_radius
    if wall < clear:
        clear = wall
    if a <= 0.0 <= b and c <= 0.0 <= e:  # inside the arena: each wall straight across (sqrt(a * a + 0 * 0))
        m0 = sqrt(a * a) - robot_radius <= sensing_range
        m1 = sqrt(b * b) - robot_radius <= sensing_range
        m2 = sqrt(c * c) - robot_radius <= sensing_range
        m3 = sqrt(e * e) - robot_radius <= sensing_range
        buf += (
            a if m0 else 0.0,
            0.0,
            1.0 if m0 else 0.0,
            b if m1 else 0.0,
            0.0,
            1.0 if m1 else 0.0,
            0.0,
            c if m2 else 0.0,
            1.0 if m2 else 0.0,
            0.0,
            e if m3 else 0.0,
            1.0 if m3 else 0.0,
        )
    else:
        w, m = sense_walls_xy(x, y, arena, sensing_range, robot_radius)
        for i in range(4):
            buf += (w[2 * i], w[2 * i + 1], 1.0 if m[i] else 0.0)
    return count, clear


#: Zero rows of the table, by the number of rows.
_ZERO_ROWS = [[0.0] * (4 * i) for i in range(65)]
