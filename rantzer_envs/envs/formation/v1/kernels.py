"""The numpy step kernels of ``formation_v1``: plain functions over the flat robot arrays of ``B`` copies.

Robots of all copies are stacked: robot ``i`` of copy ``b`` is row ``r = b N + i`` of ``q`` ``(R, 2)``, ``R = B N``.
Robot-robot pairs are global row pairs ``(P, 2)`` (only pairs of one copy). One step::

    actions -> saturate (navigation's pipeline) -> displacement
            -> static contacts: each robot swept against its candidate discs and its walls (world.contact)
            -> robot-robot contacts: swept pairs, the robots in contact held back (:func:`hold_back`)
            -> exact check of the final positions (:func:`settle`) -> sensing -> reward terms

A robot in contact stops just before its first contact (:data:`~rantzer_envs.world.pymunk_world.CONTACT_SKIN`);
the others move on. A numba twin may replace any of them; a test keeps it equal to these.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.formation.physics import all_pairs, contact_times
from rantzer_envs.envs.nav.pipeline import back_off, saturate
from rantzer_envs.scenes.spatial import close_pairs
from rantzer_envs.world.contact import Discs, Geometry
from rantzer_envs.world.walls import wall_clearance

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Up to this many robots per copy the pairs are all pairs of the copy (cheaper than a grid).
BRUTE_FORCE_MAX = 24
#: Rounds of :func:`hold_back` that shorten motions to their contacts before the robots still in contact stop.
HOLD_ROUNDS = 4


def displacement(actions: FloatArray, step_length: float) -> FloatArray:
    """Clip each component to ``[-1, 1]``, scale into the unit disc, times ``v_max dt``: ``(R, 2)``."""
    ax, ay = saturate(actions[:, 0], actions[:, 1], np)
    out = np.empty_like(actions, dtype=np.float64)
    out[:, 0] = ax * step_length
    out[:, 1] = ay * step_length
    return out


def every_pair(num_envs: int, num_robots: int) -> IntArray:
    """All row pairs ``(i, j)``, ``i < j``, of robots of one copy, copy after copy, ``(B N (N - 1) / 2, 2)``."""
    base = all_pairs(num_robots)
    return (base[None, :, :] + (np.arange(num_envs, dtype=np.int64) * num_robots)[:, None, None]).reshape(-1, 2)


def robot_pairs(
    q: FloatArray, num_envs: int, num_robots: int, reach: float, every: IntArray | None = None
) -> tuple[IntArray, FloatArray]:
    """The row pairs ``(i, j)``, ``i < j``, of robots of one copy at most ``reach`` apart, ``(P, 2)``, and
    ``q_i - q_j`` ``(P, 2)``. All pairs of each copy up to :data:`BRUTE_FORCE_MAX` robots (``every``: those
    of :func:`every_pair`, if already built), else a uniform grid per copy
    (:func:`~rantzer_envs.scenes.spatial.close_pairs`, about ``O(N)``)."""
    n = num_robots
    if n <= BRUTE_FORCE_MAX:
        pairs = every_pair(num_envs, n) if every is None else every
    else:
        parts = [close_pairs(q[b * n : (b + 1) * n], reach) + b * n for b in range(num_envs)]
        pairs = np.concatenate(parts) if parts else np.zeros((0, 2), dtype=np.int64)
    sep = q[pairs[:, 0]] - q[pairs[:, 1]]
    keep = sep[:, 0] * sep[:, 0] + sep[:, 1] * sep[:, 1] <= reach * reach
    if n <= BRUTE_FORCE_MAX:
        pairs, sep = pairs[keep], sep[keep]
    return pairs, sep


def static_fraction(alpha: FloatArray, delta: FloatArray) -> FloatArray:
    """The fraction of each motion ``(R, 2)`` that stops just before its first contact ``alpha < 1`` with a disc
    or a wall (1 where ``alpha >= 1``), ``(R,)``."""
    frac = np.ones(alpha.shape[0])
    hit = np.flatnonzero(alpha < 1.0)
    if hit.size:
        d = delta[hit]
        frac[hit] = back_off(alpha[hit], d[:, 0], d[:, 1], np)
    return frac


def hold_back(
    frac: FloatArray, delta: FloatArray, pairs: IntArray, sep: FloatArray, contact: float, rounds: int = HOLD_ROUNDS
) -> tuple[FloatArray, BoolArray]:
    """Shorten the motions ``frac * delta`` so that no robot pair touches, and which robots touched another.

    Each round solves the first contact of every pair moving simultaneously by ``frac_i delta_i`` and
    ``frac_j delta_j`` (``sep = q_i - q_j``, contact distance ``contact = 2 r_a``) and shortens the motion of each
    robot in contact to just before its earliest one. After ``rounds`` rounds the robots still in contact stop
    (``frac = 0``), round after round, until no pair touches: every pair was apart at the start, so robots
    that all stand still cannot touch. ``frac`` only decreases, so a motion that was clear of discs and walls
    stays clear.

    Returns
    -------
    frac : (R,)
    touched : (R,) bool
    """
    frac = frac.copy()
    touched = np.zeros(frac.shape[0], dtype=bool)
    if pairs.shape[0] == 0:
        return frac, touched
    i, j = pairs[:, 0], pairs[:, 1]
    for k in range(rounds + frac.shape[0] + 1):
        motion = delta * frac[:, None]
        v = motion[i] - motion[j]
        t = contact_times(sep, v, contact)
        hit = np.flatnonzero(t <= 1.0)
        if hit.size == 0:
            return frac, touched
        first = np.full(frac.shape[0], np.inf)
        np.minimum.at(first, i[hit], t[hit])
        np.minimum.at(first, j[hit], t[hit])
        rows = np.flatnonzero(first <= 1.0)
        touched[rows] = True
        if k < rounds:
            m = motion[rows]
            length2 = m[:, 0] * m[:, 0] + m[:, 1] * m[:, 1]
            moving = length2 > 0.0
            scale = np.zeros(rows.size)
            mv = rows[moving]
            scale[moving] = back_off(first[mv], motion[mv, 0], motion[mv, 1], np)
            frac[rows] *= scale
        else:
            frac[rows] = 0.0
    raise AssertionError("hold_back: robots standing still cannot touch")  # pragma: no cover


def wall_gaps(q: FloatArray, lo: FloatArray, hi: FloatArray, robot_radius: float) -> FloatArray:
    """Clearance of each robot disc to its walls ``(R,)`` (``<= 0``: touching or outside)."""
    return np.asarray(
        wall_clearance(q[:, 0], q[:, 1], lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1], robot_radius, np), dtype=np.float64
    )


def overlapping(
    q: FloatArray, geo: Geometry, lo: FloatArray, hi: FloatArray, robot_radius: float, pairs: IntArray, contact: float
) -> BoolArray:
    """Robots whose disc at ``q`` overlaps or touches a disc (``geo``: the geometry at ``q``), a wall, or
    another robot of ``pairs`` (``(R,)``, exact in floating point)."""
    bad = np.minimum.reduce(geo.surface, axis=0, initial=np.inf) <= 0.0
    bad |= wall_gaps(q, lo, hi, robot_radius) <= 0.0
    if pairs.shape[0]:
        s = q[pairs[:, 0]] - q[pairs[:, 1]]
        close = s[:, 0] * s[:, 0] + s[:, 1] * s[:, 1] <= contact * contact
        if close.any():
            bad[pairs[close, 0]] = True
            bad[pairs[close, 1]] = True
    return bad


def formation_errors(q: FloatArray, neighbours: IntArray, offset: FloatArray) -> FloatArray:
    """``q_i - q_j - c_ij`` for the neighbour slots ``neighbours`` ``(R, D)`` (global rows; padded slots point
    at the robot itself with offset 0, so their error is exactly 0), ``(R, D, 2)``."""
    return q[:, None, :] - q[neighbours] - offset


def sense_robots(
    pairs: IntArray, sep: FloatArray, num_rows: int, k: int, sensing_range: float, active: float, out: FloatArray
) -> IntArray:
    """Write the ``K`` nearest robots within ``sensing_range`` of each robot into ``out`` ``(R, K, 3)`` (zeros):
    rows ``(q_j - q_i, valid)``, nearest first (ties by row). Returns the count in range ``(R,)``.

    Dropping robots beyond the ``K`` nearest is allowed only while none of them has active repulsion
    (centre distance squared ``< active = d + 4 r_a^2``); otherwise ``ValueError`` naming ``max_sensed``.
    """
    count = np.zeros(num_rows, dtype=np.int64)
    if pairs.shape[0] == 0:
        return count
    d2 = sep[:, 0] * sep[:, 0] + sep[:, 1] * sep[:, 1]
    inside = np.flatnonzero(d2 <= sensing_range * sensing_range)
    if inside.size == 0:
        return count
    pr, dd, dist2 = pairs[inside], sep[inside], d2[inside]
    src = np.concatenate([pr[:, 0], pr[:, 1]])
    dst = np.concatenate([pr[:, 1], pr[:, 0]])
    key = np.concatenate([dist2, dist2])
    order = np.lexsort((dst, key, src))
    src, key = src[order], key[order]
    rel = np.concatenate([-dd, dd])[order]  # robot i of pair (i, j) sees q_j - q_i = -sep
    count = np.bincount(src, minlength=num_rows).astype(np.int64)
    rank = np.arange(src.size) - (np.cumsum(count) - count)[src]
    keep = rank < k
    lost = ~keep & (key < active)
    if lost.any():
        r = int(src[np.argmax(lost)])
        n_active = int(np.sum((src == r) & (key < active)))
        raise ValueError(
            f"max_sensed={k}: robot row {r} senses {int(count[r])} robots within sensing_range={sensing_range} and "
            f"{n_active} of them have active repulsion (beta < d); every active one must be sensed, so max_sensed "
            f"must be >= {n_active} there"
        )
    out[src[keep], rank[keep], 0:2] = rel[keep]
    out[src[keep], rank[keep], 2] = 1.0
    return count


def robot_discs(
    q: FloatArray, pairs: IntArray, sep: FloatArray, num_rows: int, reach: float
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """The other robots within ``reach`` (centre distance) of each robot as candidate discs env-major:
    centres ``cx, cy`` ``(R, C)`` and mask (the lidar's view of the robots)."""
    d2 = sep[:, 0] * sep[:, 0] + sep[:, 1] * sep[:, 1]
    near = np.flatnonzero(d2 <= reach * reach)
    src = np.concatenate([pairs[near, 0], pairs[near, 1]])
    dst = np.concatenate([pairs[near, 1], pairs[near, 0]])
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    count = np.bincount(src, minlength=num_rows)
    width = int(count.max(initial=0))
    cx = np.zeros((num_rows, width))
    cy = np.zeros((num_rows, width))
    mask = np.zeros((num_rows, width), dtype=bool)
    rank = np.arange(src.size) - (np.cumsum(count) - count)[src]
    cx[src, rank] = q[dst, 0]
    cy[src, rank] = q[dst, 1]
    mask[src, rank] = True
    return cx, cy, mask


def disc_geometry_rows(discs: Discs, rows: IntArray) -> Discs:
    """The candidate discs of some robots (slot-major columns ``rows``)."""
    return Discs(*(a[:, rows] for a in discs))
