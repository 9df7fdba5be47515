"""Vectorised robot-robot physics of the formation env: neighbour search, swept contacts, sensing, starts.

The fast path of the env. Broad phase: all pairs for small ``N``, a ``scipy.spatial.cKDTree`` otherwise, so
the cost stays near ``O(N)`` at fixed density. Narrow phase: the exact closed-form contact time of the
relative motion of two discs. :class:`rantzer_envs.world.World` (pymunk) is the reference implementation;
``tests/envs/test_formation_physics.py`` checks that the two agree.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from rantzer_envs.world import CONTACT_SKIN

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Up to this many robots the broad phase tests all pairs (cheaper than building a tree).
BRUTE_FORCE_MAX = 48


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
        All pairs; when given they are filtered directly instead of building a KD-tree.
    """
    if brute is not None:
        diff = q[brute[:, 0]] - q[brute[:, 1]]
        return brute[diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] <= reach * reach]
    return cKDTree(q).query_pairs(reach, output_type="ndarray").astype(np.int64, copy=False)


def contact_times(rel_start: FloatArray, rel_motion: FloatArray, contact: float) -> FloatArray:
    """Earliest ``t`` in ``[0, 1]`` with ``|p + t v| = contact`` (``inf`` if none), shape ``(P,)``.

    ``p = q_i - q_j`` ``(P, 2)`` must satisfy ``|p| > contact``; ``v = delta_i - delta_j`` ``(P, 2)``. With
    ``a = |v|^2``, ``b = p . v``, ``c = |p|^2 - contact^2 > 0`` the first root of ``a t^2 + 2 b t + c`` is
    ``c / (-b + sqrt(b^2 - a c))`` (stable form); it exists iff the pair approaches (``b < 0``) and
    ``b^2 >= a c`` (grazing included).
    """
    a = np.einsum("pi,pi->p", rel_motion, rel_motion)
    b = np.einsum("pi,pi->p", rel_start, rel_motion)
    c = np.einsum("pi,pi->p", rel_start, rel_start) - contact * contact
    disc = b * b - a * c
    hit = (b < 0.0) & (disc >= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(hit, c / (np.sqrt(np.where(hit, disc, 0.0)) - b), np.inf)
    return np.where(t <= 1.0, np.maximum(t, 0.0), np.inf)


def swept_step(
    q: FloatArray, delta: FloatArray, robot_radius: float, pairs: IntArray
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

    Returns
    -------
    new_q : ndarray, shape (N, 2)
    fraction : float
        Fraction of the motion carried out (1.0 without contact).
    contacts : ndarray, shape (C, 2)
        The pairs that touch first (empty without contact).
    """
    if len(pairs) == 0:
        return q + delta, 1.0, pairs
    p = q[pairs[:, 0]] - q[pairs[:, 1]]
    v = delta[pairs[:, 0]] - delta[pairs[:, 1]]
    t = contact_times(p, v, 2.0 * robot_radius)
    first = float(np.min(t))
    if first > 1.0:
        return q + delta, 1.0, pairs[:0]
    hits = pairs[t <= first]
    speed = float(np.max(np.linalg.norm(v[t <= first], axis=1)))
    fraction = max(0.0, first - CONTACT_SKIN / speed) if speed > 0 else 0.0
    new_q = q + fraction * delta
    gap = new_q[pairs[:, 0]] - new_q[pairs[:, 1]]
    if np.any(np.einsum("pi,pi->p", gap, gap) <= 4.0 * robot_radius**2):
        fraction, new_q = 0.0, q.copy()
    return new_q, fraction, hits


def sensed_slots(
    q: FloatArray, pairs: IntArray, sensing_range: float, max_sensed: int
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``q_j - q_i`` of the robots within ``sensing_range`` of each robot, nearest first.

    Parameters
    ----------
    q : ndarray, shape (N, 2)
    pairs : ndarray, shape (P, 2)
        Candidate pairs containing every pair within ``sensing_range``.
    sensing_range : float
    max_sensed : int
        ``K`` slots per robot.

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
    diff = q[pairs[:, 1]] - q[pairs[:, 0]]
    dist2 = np.einsum("pi,pi->p", diff, diff)
    inside = dist2 <= sensing_range * sensing_range
    if not np.any(inside):
        return relative, valid
    pr, dd, d2 = pairs[inside], diff[inside], dist2[inside]
    src = np.concatenate([pr[:, 0], pr[:, 1]])
    rel = np.concatenate([dd, -dd])
    key = np.concatenate([d2, d2])
    order = np.lexsort((key, src))
    src, rel = src[order], rel[order]
    counts = np.bincount(src, minlength=n)
    first = np.cumsum(counts) - counts
    rank = np.arange(len(src)) - first[src]
    if int(counts.max()) > max_sensed:
        worst = int(np.argmax(counts))
        raise SensingOverflowError(
            f"max_sensed={max_sensed}: robot {worst} senses {int(counts[worst])} robots within "
            f"sensing_range={sensing_range}; raise max_sensed (K) to at least {int(counts.max())}"
        )
    relative[src, rank] = rel
    valid[src, rank] = True
    return relative, valid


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
