"""Vectorised robot-robot physics of the formation env: neighbour search, swept contacts, sensing, starts.

The fast path of the env. Broad phase: all pairs for small ``N``, the world's uniform grid otherwise
(:func:`~rantzer_envs.scenes.spatial.close_pairs`), so the cost stays near ``O(N)`` at fixed density. Narrow
phase: the exact closed-form contact time of the relative motion of two discs.
:class:`rantzer_envs.world.pymunk_world.World` (pymunk) is the reference implementation;
``tests/envs/test_formation_physics.py`` checks that the two agree.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.scenes.spatial import close_pairs
from rantzer_envs.world.contact import first_contact
from rantzer_envs.world.pymunk_world import CONTACT_SKIN

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Up to this many robots the broad phase tests all pairs (cheaper than building a tree).
BRUTE_FORCE_MAX = 24


class SensingOverflowError(ValueError):
    """More robots within sensing range than the observation has slots (``max_sensed``)."""


def all_pairs(num_robots: int) -> IntArray:
    """Every pair ``(i, j)``, ``i < j``, shape ``(N (N - 1) / 2, 2)``."""
    i, j = np.triu_indices(num_robots, 1)
    return np.stack([i, j], axis=1).astype(np.int64)


def candidate_pairs(q: FloatArray, reach: float, brute: IntArray | None = None) -> IntArray:
    """Pairs ``(i, j)``, ``i < j``, with ``|q_i - q_j| <= reach``, shape ``(P, 2)``.

    Parameters
    ----------
    q : ndarray, shape (N, 2)
    reach : float
    brute : ndarray, shape (N (N - 1) / 2, 2), optional
        All pairs; when given they are filtered directly instead of indexing the points.
    """
    if brute is not None:
        diff = q[brute[:, 0]] - q[brute[:, 1]]
        return brute[diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] <= reach * reach]
    return close_pairs(q, reach)


def contact_times(rel_start: FloatArray, rel_motion: FloatArray, contact: float) -> FloatArray:
    """Earliest ``t`` in ``[0, 1]`` with ``|p + t v| = contact`` (``inf`` if none), shape ``(P,)``.

    ``p = q_i - q_j`` ``(P, 2)`` must satisfy ``|p| > contact``; ``v = delta_i - delta_j`` ``(P, 2)``. With
    ``a = |v|^2``, ``b = p . v``, ``c = |p|^2 - contact^2 > 0`` the first root of ``a t^2 + 2 b t + c`` is
    ``c / (-b + sqrt(b^2 - a c))`` (stable form, positive denominator); it exists iff the pair approaches
    (``b < 0``) and ``b^2 >= a c`` (grazing included): :func:`~rantzer_envs.world.contact.first_contact`.
    """
    b = np.einsum("pi,pi->p", rel_start, rel_motion)
    c = np.einsum("pi,pi->p", rel_start, rel_start) - contact * contact
    hit, th = first_contact(-b, np.einsum("pi,pi->p", rel_motion, rel_motion), c)
    t = np.full(len(b), np.inf)
    if hit.size:
        t[hit] = np.where(th <= 1.0, np.maximum(th, 0.0), np.inf)
    return t


def swept_step(
    q: FloatArray,
    delta: FloatArray,
    robot_radius: float,
    pairs: IntArray,
    start_separation: FloatArray | None = None,
    max_step: float | None = None,
) -> tuple[FloatArray, float, IntArray]:
    """Move every robot by ``delta`` simultaneously, stopping all of them just before the first contact.

    Parameters
    ----------
    q : ndarray, shape (N, 2)
        Non-overlapping positions.
    delta : ndarray, shape (N, 2)
    robot_radius : float
    pairs : ndarray, shape (P, 2)
        Candidate pairs: must contain every pair that can come within ``2 r_a`` during the motion.
    start_separation : ndarray, shape (P, 2), optional
        ``q_i - q_j`` per pair before the move, if already known.
    max_step : float, optional
        A bound on every ``|delta_i|``: pairs more than ``2 r_a + 2 max_step`` apart are skipped.

    Returns
    -------
    new_q : ndarray, shape (N, 2)
    fraction : float
        Fraction of the motion carried out (1.0 without contact).
    contacts : ndarray, shape (C, 2)
        The pairs that touch first (empty without contact).
    """
    p = q[pairs[:, 0]] - q[pairs[:, 1]] if start_separation is None else start_separation
    if max_step is not None:
        close = np.einsum("pi,pi->p", p, p) <= (2.0 * robot_radius + 2.0 * max_step) ** 2
        if not close.any():
            return q + delta, 1.0, pairs[:0]
        pairs, p = pairs[close], p[close]
    v = delta[pairs[:, 0]] - delta[pairs[:, 1]]
    t = contact_times(p, v, 2.0 * robot_radius)
    first = float(t.min()) if len(t) else np.inf
    if first > 1.0:
        return q + delta, 1.0, pairs[:0]
    touching = t <= first
    hits = pairs[touching]
    vt = v[touching]
    speed = float(np.sqrt(np.einsum("pi,pi->p", vt, vt)).max())
    fraction = max(0.0, first - CONTACT_SKIN / speed) if speed > 0 else 0.0
    # pairs skipped by max_step stay more than 2 r_a apart; check the others after backing off
    sep = p + fraction * v
    if (np.einsum("pi,pi->p", sep, sep) <= 4.0 * robot_radius**2).any():
        return q.copy(), 0.0, hits
    return q + fraction * delta, fraction, hits


def sensed_slots(
    q: FloatArray,
    pairs: IntArray,
    sensing_range: float,
    max_sensed: int,
    separation: FloatArray | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``q_j - q_i`` of the robots within ``sensing_range`` of each robot, nearest first (ties by index).

    Parameters
    ----------
    q : ndarray, shape (N, 2)
    pairs : ndarray, shape (P, 2)
        Candidate pairs containing every pair within ``sensing_range``.
    sensing_range : float
    max_sensed : int
        ``K`` slots per robot.
    separation : ndarray, shape (P, 2), optional
        ``q_i - q_j`` per pair if already known (from :func:`swept_step`).

    Returns
    -------
    relative : ndarray, shape (N, K, 2)
        0 in empty slots.
    valid : ndarray, shape (N, K)

    Raises
    ------
    SensingOverflowError
        If a robot senses more than ``K`` robots (no silent truncation).
    """
    n = len(q)
    relative = np.zeros((n, max_sensed, 2))
    valid = np.zeros((n, max_sensed), dtype=bool)
    if len(pairs) == 0:
        return relative, valid
    sep = q[pairs[:, 0]] - q[pairs[:, 1]] if separation is None else separation
    dist2 = sep[:, 0] * sep[:, 0] + sep[:, 1] * sep[:, 1]
    inside = dist2 <= sensing_range * sensing_range
    if not inside.any():
        return relative, valid
    pr, dd, d2 = pairs[inside], sep[inside], dist2[inside]
    src = np.concatenate([pr[:, 0], pr[:, 1]])
    dst = np.concatenate([pr[:, 1], pr[:, 0]])
    order = np.lexsort((dst, np.concatenate([d2, d2]), src))
    src = src[order]
    counts = np.bincount(src, minlength=n)
    if int(counts.max()) > max_sensed:
        raise _overflow(max_sensed, sensing_range, counts)
    rank = np.arange(len(src)) - (np.cumsum(counts) - counts)[src]
    # robot i sees q_j - q_i = -sep for its pairs (i, j); robot j sees +sep
    relative[src, rank] = np.concatenate([-dd, dd])[order]
    valid[src, rank] = True
    return relative, valid


def _overflow(max_sensed: int, sensing_range: float, counts: NDArray[np.int64]) -> SensingOverflowError:
    worst = int(np.argmax(counts))
    return SensingOverflowError(
        f"max_sensed={max_sensed}: robot {worst} senses {int(counts[worst])} robots within "
        f"sensing_range={sensing_range}; raise max_sensed (K) to at least {int(counts.max())}"
    )


def pair_matrices(q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``diff[i, j] = q_j - q_i`` ``(N, N, 2)`` and ``d2[i, j] = |q_j - q_i|^2`` ``(N, N)``, diagonal inf.

    The small-``N`` path: one matrix serves the sensing and, at the next step, the sweep's broad phase.
    """
    diff = q[None, :, :] - q[:, None, :]
    d2 = np.einsum("ijk,ijk->ij", diff, diff)
    d2.flat[:: len(q) + 1] = np.inf
    return diff, d2


def sensed_slots_dense(
    diff: FloatArray, d2: FloatArray, sensing_range: float, max_sensed: int
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """:func:`sensed_slots` from the matrices of :func:`pair_matrices` (fewer numpy calls; small ``N``).

    Same results (nearest first, ties by index), same :class:`SensingOverflowError`.
    """
    n = len(d2)
    if d2.min(initial=np.inf) > sensing_range * sensing_range:
        return np.zeros((n, max_sensed, 2)), np.zeros((n, max_sensed), dtype=bool)
    rows = _rows(n)
    order = d2.argsort(axis=1, kind="stable")
    inside = d2[rows, order] <= sensing_range * sensing_range
    if max_sensed < n - 1 and inside[:, max_sensed].any():
        raise _overflow(max_sensed, sensing_range, inside.sum(axis=1))
    valid = inside[:, :max_sensed]
    return diff[rows, order[:, :max_sensed]] * valid[..., None], valid


@lru_cache(maxsize=16)
def _rows(n: int) -> IntArray:
    """``arange(n)[:, None]``, read-only and cached."""
    out = np.arange(n, dtype=np.int64)[:, None]
    out.setflags(write=False)
    return out


def random_positions(
    rng: np.random.Generator,
    num_robots: int,
    arena: tuple[tuple[float, float], tuple[float, float]],
    min_distance: float,
    margin: float,
    max_rounds: int = 200,
) -> FloatArray:
    """Uniform positions in ``arena`` (shrunk by ``margin``) with all centre distances ``> min_distance``.

    Draws all robots, then redraws one robot of every too-close pair until none is left.

    Returns
    -------
    ndarray, shape (N, 2)
    """
    lo = np.array(arena[0], dtype=np.float64) + margin
    hi = np.array(arena[1], dtype=np.float64) - margin
    if np.any(hi <= lo):
        raise ValueError(f"arena={arena}: too small for robots with margin {margin}")
    q = rng.uniform(lo, hi, size=(num_robots, 2))
    brute = all_pairs(num_robots) if num_robots <= BRUTE_FORCE_MAX else None
    for _round in range(max_rounds):
        close = candidate_pairs(q, min_distance, brute)
        if len(close) == 0:
            return q
        redo = np.unique(close[:, 1])
        q[redo] = rng.uniform(lo, hi, size=(len(redo), 2))
    raise ValueError(
        f"arena={arena}: could not place {num_robots} robots at least {min_distance:.6g} apart; "
        "enlarge the arena or give start positions"
    )
