"""Formation potential ``phi = a + r_F`` and the decentralized controller (8) (docs/theory.md, "Formations" and
"Derivatives and traces").

Positions have shape ``(..., N, 2)``. The graph is given by directed ``edges`` ``(E, 2)`` (each
undirected edge once, ``(i, j)``) with offsets ``c_ij`` ``(E, 2)``: the desired ``q_i - q_j``.

.. math::

    \\gamma_i = \\frac{k_f}{2} \\sum_{j \\in N_i} |q_i - q_j - c_{ij}|^2, \\quad a = \\sum_i \\gamma_i,
    \\quad r_F = \\sum_i \\sum_{j \\in M_i} r(\\beta_{ij}), \\quad \\beta_{ij} = |q_i - q_j|^2 - 4 r_a^2

``M_i`` are the robots within ``sensing_range`` (a centre distance) of robot ``i``. Controller (8),
``u_i = -sum_{j in M_i} dV_ij/dq_i - d gamma_i / dq_i``, equals ``-(1/2) grad phi``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.core.profile import FloatArray, RepulsiveProfile

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class NeighbourTable:
    """Per-robot communication sets ``N_i`` padded to the maximum degree.

    Attributes
    ----------
    index : ndarray, shape (N, D)
        Neighbour ``j`` of robot ``i`` in slot ``k`` (0 in padded slots).
    offset : ndarray, shape (N, D, 2)
        ``c_ij`` for that slot (0 in padded slots).
    valid : ndarray, shape (N, D)
        True where the slot holds a neighbour.
    """

    index: IntArray
    offset: FloatArray
    valid: BoolArray

    @property
    def degrees(self) -> IntArray:
        """``|N_i|``, shape ``(N,)``."""
        return np.sum(self.valid, axis=1)


def neighbour_table(num_robots: int, edges: ArrayLike, offsets: ArrayLike) -> NeighbourTable:
    """Build the padded ``N_i`` table; edge ``(i, j)`` with ``c_ij`` also gives ``c_ji = -c_ij``."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    c = np.asarray(offsets, dtype=np.float64).reshape(-1, 2)
    lists: list[list[tuple[int, FloatArray]]] = [[] for _ in range(num_robots)]
    for (i, j), cij in zip(e, c):
        lists[int(i)].append((int(j), cij))
        lists[int(j)].append((int(i), -cij))
    width = max((len(row) for row in lists), default=0)
    index = np.zeros((num_robots, width), dtype=np.int64)
    offset = np.zeros((num_robots, width, 2))
    valid = np.zeros((num_robots, width), dtype=bool)
    for i, row in enumerate(lists):
        for k, (j, cij) in enumerate(row):
            index[i, k], offset[i, k], valid[i, k] = j, cij, True
    return NeighbourTable(index=index, offset=offset, valid=valid)


def edge_errors(q: ArrayLike, edges: ArrayLike, offsets: ArrayLike) -> FloatArray:
    """``q_i - q_j - c_ij`` per edge, shape ``(..., E, 2)``."""
    qa = np.asarray(q, dtype=np.float64)
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    return qa[..., e[:, 0], :] - qa[..., e[:, 1], :] - np.asarray(offsets, dtype=np.float64)


def attractive_potential(q: ArrayLike, edges: ArrayLike, offsets: ArrayLike, k_f: float) -> FloatArray:
    """``a(q) = sum_i gamma_i = k_f sum_edges |q_i - q_j - c_ij|^2``, shape ``(...)``."""
    err = edge_errors(q, edges, offsets)
    return k_f * np.einsum("...ei,...ei->...", err, err)


def gamma(q: ArrayLike, table: NeighbourTable, k_f: float) -> FloatArray:
    """``gamma_i`` per robot (7), shape ``(..., N)``."""
    err = local_errors(q, table)
    sq = np.einsum("...ki,...ki->...k", err, err) * table.valid
    return 0.5 * k_f * np.sum(sq, axis=-1)


def local_errors(q: ArrayLike, table: NeighbourTable) -> FloatArray:
    """``q_i - q_j - c_ij`` for each robot's neighbour slots, shape ``(..., N, D, 2)`` (0 when padded)."""
    qa = np.asarray(q, dtype=np.float64)
    err = qa[..., :, None, :] - qa[..., table.index, :] - table.offset
    return np.where(table.valid[..., None], err, 0.0)


def pair_offsets(q: ArrayLike) -> FloatArray:
    """``q_i - q_j`` for all ordered pairs, shape ``(..., N, N, 2)``."""
    qa = np.asarray(q, dtype=np.float64)
    return qa[..., :, None, :] - qa[..., None, :, :]


def sensed_mask(q: ArrayLike, sensing_range: float) -> BoolArray:
    """``j in M_i``: ``|q_i - q_j| <= sensing_range`` and ``j != i``, shape ``(..., N, N)``."""
    diff = pair_offsets(q)
    dist2 = np.einsum("...i,...i->...", diff, diff)
    n = dist2.shape[-1]
    return (dist2 <= sensing_range**2) & ~np.eye(n, dtype=bool)


def pair_betas(q: ArrayLike, robot_radius: float) -> FloatArray:
    """``beta_ij = |q_i - q_j|^2 - 4 r_a^2``, shape ``(..., N, N)`` (diagonal meaningless)."""
    diff = pair_offsets(q)
    return np.einsum("...i,...i->...", diff, diff) - 4.0 * robot_radius**2


def repulsive_potential(
    q: ArrayLike, profile: RepulsiveProfile, robot_radius: float, sensing_range: float
) -> FloatArray:
    """``r_F = sum_i sum_{j in M_i} r(beta_ij)``, shape ``(...)``; ``+inf`` on overlap."""
    beta = pair_betas(q, robot_radius)
    mask = sensed_mask(q, sensing_range)
    with np.errstate(invalid="ignore"):
        values = np.where(mask, profile.value(beta), 0.0)
    return np.sum(values, axis=(-2, -1))


def phi(
    q: ArrayLike,
    edges: ArrayLike,
    offsets: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
) -> FloatArray:
    """``phi = a + r_F``, shape ``(...)``."""
    return attractive_potential(q, edges, offsets, k_f) + repulsive_potential(q, profile, robot_radius, sensing_range)


def grad_phi(
    q: ArrayLike,
    edges: ArrayLike,
    offsets: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
) -> FloatArray:
    """``grad phi`` in ``R^{2N}``, returned as shape ``(..., N, 2)``.

    ``d a / d q_i = 2 k_f sum_{j in N_i} (q_i - q_j - c_ij)`` and, with the symmetric sensed mask,
    ``d r_F / d q_i = 4 sum_{j in M_i} r'(beta_ij) (q_i - q_j)``.
    """
    qa = np.asarray(q, dtype=np.float64)
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    err = edge_errors(qa, e, offsets)
    incidence = np.zeros((len(e), qa.shape[-2]))
    incidence[np.arange(len(e)), e[:, 0]] = 1.0
    incidence[np.arange(len(e)), e[:, 1]] = -1.0
    grad = 2.0 * k_f * np.einsum("en,...ei->...ni", incidence, err)
    diff = pair_offsets(qa)
    mask = sensed_mask(qa, sensing_range)
    beta = pair_betas(qa, robot_radius)
    d1 = np.where(mask, profile.d1(np.where(mask, beta, profile.d)), 0.0)
    return grad + 4.0 * np.einsum("...ij,...ijk->...ik", d1, diff)


def trace_hess_phi(
    q: ArrayLike,
    degrees: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
) -> FloatArray:
    """``trace Hess phi = 4 k_f sum_i |N_i| + sum_i sum_{j in M_i} 8 V' + 8 (beta_ij + 4 r_a^2) V''``.

    docs/theory.md, "Derivatives and traces" (the paper prints half of each term). Shape ``(...)``.
    """
    beta = pair_betas(q, robot_radius)
    mask = sensed_mask(q, sensing_range)
    b = np.where(mask, beta, profile.d)
    terms = 8.0 * profile.d1(b) + 8.0 * (b + 4.0 * robot_radius**2) * profile.d2(b)
    return 4.0 * k_f * float(np.sum(degrees)) + np.sum(np.where(mask, terms, 0.0), axis=(-2, -1))


def local_controller(
    errors: ArrayLike,
    neighbour_valid: ArrayLike,
    sensed_relative: ArrayLike,
    sensed_valid: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
) -> FloatArray:
    """Controller (8) for robots from their local information only.

    Parameters
    ----------
    errors : array, shape (..., D, 2)
        ``q_i - q_j - c_ij`` for ``j in N_i`` (any value where not valid).
    neighbour_valid : array, shape (..., D)
    sensed_relative : array, shape (..., K, 2)
        ``q_j - q_i`` for ``j in M_i``.
    sensed_valid : array, shape (..., K)

    Returns
    -------
    ndarray, shape (..., 2)
        ``u_i = -sum_{j in M_i} 2 r'(beta_ij) (q_i - q_j) - k_f sum_{j in N_i} (q_i - q_j - c_ij)``.
    """
    err = np.asarray(errors, dtype=np.float64)
    nvalid = np.asarray(neighbour_valid, dtype=bool)
    svalid = np.asarray(sensed_valid, dtype=bool)
    # padded slots may hold any value (nan included): zero them before they meet 0 * value
    rel = np.where(svalid[..., None], np.asarray(sensed_relative, dtype=np.float64), 0.0)
    attract = k_f * np.sum(np.where(nvalid[..., None], err, 0.0), axis=-2)
    beta = np.einsum("...i,...i->...", rel, rel) - 4.0 * robot_radius**2
    d1 = np.where(svalid, profile.d1(np.where(svalid, beta, profile.d)), 0.0)
    # dV_ij/dq_i = 2 r'(beta_ij) (q_i - q_j) = -2 r'(beta_ij) * rel
    repulse = -2.0 * np.einsum("...k,...ki->...i", d1, rel)
    return -repulse - attract


def controller_8(
    q: ArrayLike,
    table: NeighbourTable,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
) -> FloatArray:
    """Controller (8) for every robot, each from its own ``N_i`` and ``M_i``; shape ``(..., N, 2)``."""
    qa = np.asarray(q, dtype=np.float64)
    errors = local_errors(qa, table)
    rel = -pair_offsets(qa)  # rel[..., i, j] = q_j - q_i
    mask = sensed_mask(qa, sensing_range)
    return local_controller(errors, table.valid, rel, mask, k_f, profile, robot_radius)
