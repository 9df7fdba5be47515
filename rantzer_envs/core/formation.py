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


def hess_phi(
    q: ArrayLike,
    edges: ArrayLike,
    offsets: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
) -> FloatArray:
    """``Hess phi`` in ``R^{2N}`` (coordinates ``(x_1, y_1, ..., x_N, y_N)``), shape ``(..., 2N, 2N)``.

    The attraction gives ``2 k_f L (x) I_2`` (``L`` the graph Laplacian); each sensed pair, with
    ``d = q_i - q_j``, gives ``B = 4 r'(beta_ij) I_2 + 8 r''(beta_ij) d d^T`` on the blocks ``ii`` and ``jj``
    and ``-B`` on ``ij`` and ``ji`` (the mask is symmetric and each ordered pair holds ``r(beta_ij)`` once).
    Its trace is :func:`trace_hess_phi`. docs/theory.md, "Derivatives and traces".
    """
    qa = np.asarray(q, dtype=np.float64)
    n = qa.shape[-2]
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    lap = np.zeros((n, n))
    np.add.at(lap, (e[:, 0], e[:, 0]), 1.0)
    np.add.at(lap, (e[:, 1], e[:, 1]), 1.0)
    np.add.at(lap, (e[:, 0], e[:, 1]), -1.0)
    np.add.at(lap, (e[:, 1], e[:, 0]), -1.0)
    diff = pair_offsets(qa)
    mask = sensed_mask(qa, sensing_range)
    beta = np.where(mask, pair_betas(qa, robot_radius), profile.d)
    d1 = np.where(mask, profile.d1(beta), 0.0)
    d2 = np.where(mask, profile.d2(beta), 0.0)
    # off-diagonal blocks (i != j): -B per ordered pair; the diagonal block ii is minus their sum
    blocks = -(
        4.0 * d1[..., None, None] * np.eye(2) + 8.0 * d2[..., None, None] * diff[..., :, None] * diff[..., None, :]
    )
    idx = np.arange(n)
    blocks[..., idx, idx, :, :] = 0.0
    blocks[..., idx, idx, :, :] = -np.sum(blocks, axis=-3)
    blocks = blocks + 2.0 * k_f * lap[:, :, None, None] * np.eye(2)
    return np.swapaxes(blocks, -3, -2).reshape(*qa.shape[:-2], 2 * n, 2 * n)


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
    beta_floor: float | None = None,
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
    beta_floor : float, optional
        ``beta_ij`` below it is raised to it (> 0): observations rounded to float32 may put two touching robots
        at ``beta <= 0``, where ``r'`` is undefined; the floor keeps the repulsion finite and pointing apart.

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
    if beta_floor is not None:
        beta = np.maximum(beta, beta_floor)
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


#: The local goal controller's floor of ``beta``, relative to the squared contact distance (``4 r_a^2``, ``R_o^2``).
BETA_FLOOR_RELATIVE = 1e-6


# -- the goal task: formation (8) + obstacle repulsion (section V) + the goal slots q* + c_i --------------------
# docs/theory.md, "A formation sent to a goal". phi_G = a + r_F + r_O + g with r_O = 2 sum_i sum_o r(beta_io),
# g = k_g sum_i |q_i - q* - c_i|^2 (every robot term counted twice, as in a and r_F), so that the controller
# u_i = -(1/2) d phi_G / d q_i is controller (8) plus the obstacle repulsion and the goal term.


def goal_errors(q: ArrayLike, desired: ArrayLike, goal: ArrayLike) -> FloatArray:
    """``q_i - q* - c_i``, shape ``(..., N, 2)`` (``desired`` ``c_i`` ``(N, 2)``, ``goal`` ``q*`` ``(..., 2)``)."""
    qa = np.asarray(q, dtype=np.float64)
    g = np.asarray(goal, dtype=np.float64)[..., None, :]
    return qa - g - np.asarray(desired, dtype=np.float64)


def obstacle_betas(q: ArrayLike, centers: ArrayLike, inflated: ArrayLike) -> FloatArray:
    """``beta_io = |q_i - q_o|^2 - R_o^2`` (``R_o`` inflated by ``r_a``), shape ``(..., N, M)``."""
    qa = np.asarray(q, dtype=np.float64)
    diff = qa[..., :, None, :] - np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    return np.einsum("...i,...i->...", diff, diff) - np.asarray(inflated, dtype=np.float64) ** 2


def phi_goal(
    q: ArrayLike,
    edges: ArrayLike,
    offsets: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
    desired: ArrayLike,
    goal: ArrayLike,
    k_g: float,
    centers: ArrayLike,
    inflated: ArrayLike,
) -> FloatArray:
    """``phi_G = a + r_F + 2 sum_i sum_o r(beta_io) + k_g sum_i |q_i - q* - c_i|^2``, shape ``(...)``."""
    base = phi(q, edges, offsets, k_f, profile, robot_radius, sensing_range)
    e = goal_errors(q, desired, goal)
    beta = obstacle_betas(q, centers, inflated)
    with np.errstate(invalid="ignore"):
        obstacles = 2.0 * np.sum(profile.value(beta), axis=(-2, -1))
    return base + obstacles + k_g * np.einsum("...ni,...ni->...", e, e)


def grad_phi_goal(
    q: ArrayLike,
    edges: ArrayLike,
    offsets: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
    desired: ArrayLike,
    goal: ArrayLike,
    k_g: float,
    centers: ArrayLike,
    inflated: ArrayLike,
) -> FloatArray:
    """``grad phi_G``, shape ``(..., N, 2)``: :func:`grad_phi` plus ``4 sum_o r'(beta_io) (q_i - q_o)`` plus
    ``2 k_g (q_i - q* - c_i)``."""
    qa = np.asarray(q, dtype=np.float64)
    grad = grad_phi(qa, edges, offsets, k_f, profile, robot_radius, sensing_range)
    diff = qa[..., :, None, :] - np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    d1 = profile.d1(obstacle_betas(qa, centers, inflated))
    return grad + 4.0 * np.einsum("...nm,...nmi->...ni", d1, diff) + 2.0 * k_g * goal_errors(qa, desired, goal)


def hess_phi_goal(
    q: ArrayLike,
    edges: ArrayLike,
    offsets: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
    k_g: float,
    centers: ArrayLike,
    inflated: ArrayLike,
) -> FloatArray:
    """``Hess phi_G`` in ``R^{2N}``, shape ``(..., 2N, 2N)``: :func:`hess_phi` plus, on each robot's diagonal block,
    ``sum_o 4 r'(beta_io) I_2 + 8 r''(beta_io) (q_i - q_o)(q_i - q_o)^T`` plus ``2 k_g I_2``. Its trace is
    :func:`trace_hess_phi_goal`. docs/theory.md, "A formation sent to a goal"."""
    qa = np.asarray(q, dtype=np.float64)
    n = qa.shape[-2]
    hess = hess_phi(qa, edges, offsets, k_f, profile, robot_radius, sensing_range)
    diff = qa[..., :, None, :] - np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    beta = obstacle_betas(qa, centers, inflated)
    d1, d2 = profile.d1(beta), profile.d2(beta)
    blocks = 4.0 * np.sum(d1, axis=-1)[..., None, None] * np.eye(2) + 8.0 * np.einsum(
        "...nm,...nmi,...nmj->...nij", d2, diff, diff
    )
    blocks = blocks + 2.0 * k_g * np.eye(2)
    idx = np.arange(n)
    view = hess.reshape(*qa.shape[:-2], n, 2, n, 2)
    view[..., idx, :, idx, :] += np.moveaxis(blocks, -3, 0) if blocks.ndim > 3 else blocks
    return hess


def trace_hess_phi_goal(
    q: ArrayLike,
    degrees: ArrayLike,
    k_f: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    sensing_range: float,
    k_g: float,
    centers: ArrayLike,
    inflated: ArrayLike,
) -> FloatArray:
    """``trace Hess phi_G`` in ``R^{2N}``, shape ``(...)``: :func:`trace_hess_phi` plus
    ``8 sum_i sum_o [r'(beta_io) + (beta_io + R_o^2) r''(beta_io)]`` plus ``4 k_g N``."""
    qa = np.asarray(q, dtype=np.float64)
    base = trace_hess_phi(qa, degrees, k_f, profile, robot_radius, sensing_range)
    beta = obstacle_betas(qa, centers, inflated)
    r2 = np.asarray(inflated, dtype=np.float64) ** 2
    obstacles = 8.0 * np.sum(profile.d1(beta) + (beta + r2) * profile.d2(beta), axis=(-2, -1))
    return base + obstacles + 4.0 * k_g * qa.shape[-2]


def gain_bound_goal(
    profile: RepulsiveProfile,
    robot_radius: float,
    degrees: ArrayLike,
    k_f: float,
    inflated: ArrayLike,
    max_active: int | None = None,
) -> float:
    """The goal gain that makes ``trace Hess phi_G > 0`` everywhere in free space
    (docs/theory.md, "A formation sent to a goal"): ``k_g > 2 m2 (N - 1) + 2 m1 A - k_f sum_j |N_j| / N``
    (clipped at 0), with ``m2`` of the robots, ``m1`` maximised over the obstacles' inflated radii
    ``inflated`` ``(M,)`` and ``A`` the most obstacle zones that overlap at a point (``max_active``; default ``M``).

    With ``k_f`` at bound (11) and ``A = M`` it reads ``k_g > 2 M m1``: bound (6) for ``k_a = k_g / 2``, the
    single robot's gain in the same convention.
    """
    deg = np.asarray(degrees, dtype=np.float64).reshape(-1)
    n = deg.size
    radii = np.asarray(inflated, dtype=np.float64).reshape(-1)
    if n < 2 or float(np.sum(deg)) <= 0:
        raise ValueError(f"degrees={deg.tolist()!r}: need N >= 2 robots and at least one edge")
    active = radii.size if max_active is None else min(int(max_active), radii.size)
    if active < 0:
        raise ValueError(f"max_active={max_active!r}: must be >= 0")
    pair = profile.trace_gap(2.0 * robot_radius)
    obstacle = max((profile.trace_gap(float(r)) for r in np.unique(radii)), default=0.0)
    return max(0.0, 2.0 * pair * (n - 1) + 2.0 * obstacle * active - k_f * float(np.sum(deg)) / n)


def local_goal_controller(
    errors: ArrayLike,
    neighbour_valid: ArrayLike,
    sensed_relative: ArrayLike,
    sensed_valid: ArrayLike,
    obstacle_offset: ArrayLike,
    obstacle_radius: ArrayLike,
    obstacle_valid: ArrayLike,
    goal_offset: ArrayLike | None,
    k_f: float,
    k_g: float,
    profile: RepulsiveProfile,
    robot_radius: float,
    attraction_cap: float | None = None,
) -> FloatArray:
    """``u_i = -(1/2) d phi_G / d q_i`` from robot ``i``'s local information, shape ``(..., 2)``.

    :func:`local_controller` (controller (8)) plus ``-2 sum_o r'(beta_io) (q_i - q_o)`` over the sensed
    obstacles (``obstacle_offset`` ``q_o - q_i`` ``(..., K_o, 2)``, inflated radii ``(..., K_o)``, mask) plus
    ``k_g (q* + c_i - q_i)`` (``goal_offset`` ``(..., 2)``; None: no goal term). Observations rounded to
    float32 may put a robot touching a disc at ``beta <= 0``: every ``beta`` is raised to
    :data:`BETA_FLOOR_RELATIVE` times the squared contact distance, so the repulsion stays finite and points away.
    ``attraction_cap``: the attractive part (formation and goal terms) is scaled down to at most this speed
    before the repulsion is added (None: not capped), so that near a contact the repulsion, which grows
    without bound, outweighs it at a gap a time step can resolve.
    """
    floor = BETA_FLOOR_RELATIVE * 4.0 * robot_radius**2
    nvalid = np.asarray(neighbour_valid, dtype=bool)
    svalid = np.asarray(sensed_valid, dtype=bool)
    # controller (8) split into its repulsive and its attractive part (each from the one local_controller)
    u = local_controller(errors, np.zeros_like(nvalid), sensed_relative, svalid, k_f, profile, robot_radius, floor)
    attract = local_controller(errors, nvalid, sensed_relative, np.zeros_like(svalid), k_f, profile, robot_radius)
    if goal_offset is not None:
        attract = attract + k_g * np.asarray(goal_offset, dtype=np.float64)
    if attraction_cap is not None:
        norm = np.sqrt(np.einsum("...i,...i->...", attract, attract))[..., None]
        attract = attract * (attraction_cap / np.maximum(norm, attraction_cap))
    u = u + attract
    ovalid = np.asarray(obstacle_valid, dtype=bool)
    off = np.where(ovalid[..., None], np.asarray(obstacle_offset, dtype=np.float64), 0.0)
    radius = np.asarray(obstacle_radius, dtype=np.float64)
    beta = np.maximum(np.einsum("...i,...i->...", off, off) - radius * radius, BETA_FLOOR_RELATIVE * radius * radius)
    d1 = np.where(ovalid, profile.d1(np.where(ovalid, beta, profile.d)), 0.0)
    # -2 r'(beta) (q_i - q_o) = 2 r'(beta) (q_o - q_i)
    return u + 2.0 * np.einsum("...k,...ki->...i", d1, off)
