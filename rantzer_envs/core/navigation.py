"""Single-robot potential ``phi = a + r_S`` and its derivatives (docs/theory.md, "The model" and "Derivatives and
traces").

.. math::

    \\beta_o(q) = |q - q_o|^2 - R_o^2, \\quad a(q) = k_a |q - q^*|^2, \\quad
    \\varphi(q) = a(q) + \\sum_o r(\\beta_o(q)), \\quad u = -\\nabla\\varphi

with ``R_o = r_o + robot_radius``. All functions take points of shape ``(..., 2)``, obstacle centres
``(M, 2)`` and radii ``(M,)``, never mutate their inputs, and return finite values in free space.
Inside an obstacle ``phi`` is ``+inf`` and the derivatives are ``nan``.

The ``local_*`` functions evaluate the same equations at the robot from what it senses, one robot per row:
the goal offset ``q* - q`` ``(..., 2)``, a per-row obstacle table of offsets ``q_o - q`` ``(..., K, 2)``,
inflated radii ``(..., K)`` and a valid mask ``(..., K)``, and a gain per row.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.core.profile import FloatArray, RepulsiveProfile


def _prepare(
    q: ArrayLike, centers: ArrayLike, radii: ArrayLike, robot_radius: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Offsets ``q - q_o`` ``(..., M, 2)``, betas ``(..., M)`` and inflated radii ``(M,)``."""
    qa = np.asarray(q, dtype=np.float64)
    ca = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    ra = np.asarray(radii, dtype=np.float64).reshape(-1) + robot_radius
    if ra.shape[0] != ca.shape[0]:
        raise ValueError(f"radii: {ra.shape[0]} given for {ca.shape[0]} obstacle centers; need one radius per center")
    if qa.shape[-1:] != (2,):
        raise ValueError(f"q has shape {qa.shape}: points must have shape (..., 2)")
    diff = qa[..., None, :] - ca
    beta = np.einsum("...i,...i->...", diff, diff) - ra**2
    return diff, beta, ra


def obstacle_betas(q: ArrayLike, centers: ArrayLike, radii: ArrayLike, robot_radius: float = 0.0) -> FloatArray:
    """``beta_o(q)`` for every obstacle, shape ``(..., M)`` (docs/theory.md, "The model")."""
    return _prepare(q, centers, radii, robot_radius)[1]


def repulsive_potential(
    q: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    profile: RepulsiveProfile,
    robot_radius: float = 0.0,
) -> FloatArray:
    """``r_S(q) = sum_o r(beta_o(q))``, shape ``(...)``."""
    _, beta, _ = _prepare(q, centers, radii, robot_radius)
    return np.sum(profile.value(beta), axis=-1)


def repulsive_gradient(
    q: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    profile: RepulsiveProfile,
    robot_radius: float = 0.0,
) -> FloatArray:
    """``grad r_S(q) = sum_o 2 r'(beta_o) (q - q_o)``, shape ``(..., 2)``."""
    diff, beta, _ = _prepare(q, centers, radii, robot_radius)
    return np.einsum("...m,...mi->...i", 2.0 * profile.d1(beta), diff)


def repulsive_hessian(
    q: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    profile: RepulsiveProfile,
    robot_radius: float = 0.0,
) -> FloatArray:
    """``Hess r_S(q) = sum_o 2 r' I + 4 r'' (q - q_o)(q - q_o)^T``, shape ``(..., 2, 2)``."""
    diff, beta, _ = _prepare(q, centers, radii, robot_radius)
    d1 = profile.d1(beta)
    d2 = profile.d2(beta)
    outer = np.einsum("...m,...mi,...mj->...ij", 4.0 * d2, diff, diff)
    return outer + 2.0 * np.sum(d1, axis=-1)[..., None, None] * np.eye(2)


def attractive_potential(q: ArrayLike, goal: ArrayLike, k_a: float) -> FloatArray:
    """``a(q) = k_a |q - q*|^2``, shape ``(...)``."""
    e = np.asarray(q, dtype=np.float64) - np.asarray(goal, dtype=np.float64)
    return k_a * np.einsum("...i,...i->...", e, e)


def phi(
    q: ArrayLike,
    goal: ArrayLike,
    k_a: float,
    centers: ArrayLike,
    radii: ArrayLike,
    profile: RepulsiveProfile,
    robot_radius: float = 0.0,
) -> FloatArray:
    """``phi(q) = a(q) + r_S(q)``, shape ``(...)``; ``+inf`` inside an obstacle."""
    return attractive_potential(q, goal, k_a) + repulsive_potential(q, centers, radii, profile, robot_radius)


def grad_phi(
    q: ArrayLike,
    goal: ArrayLike,
    k_a: float,
    centers: ArrayLike,
    radii: ArrayLike,
    profile: RepulsiveProfile,
    robot_radius: float = 0.0,
) -> FloatArray:
    """``grad phi(q) = 2 k_a (q - q*) + grad r_S(q)``, shape ``(..., 2)``."""
    e = np.asarray(q, dtype=np.float64) - np.asarray(goal, dtype=np.float64)
    return 2.0 * k_a * e + repulsive_gradient(q, centers, radii, profile, robot_radius)


def hess_phi(
    q: ArrayLike,
    goal: ArrayLike,
    k_a: float,
    centers: ArrayLike,
    radii: ArrayLike,
    profile: RepulsiveProfile,
    robot_radius: float = 0.0,
) -> FloatArray:
    """``Hess phi(q) = 2 k_a I + Hess r_S(q)``, shape ``(..., 2, 2)``."""
    del goal  # the attractive Hessian does not depend on the goal
    return 2.0 * k_a * np.eye(2) + repulsive_hessian(q, centers, radii, profile, robot_radius)


def trace_hess_phi(
    q: ArrayLike,
    k_a: float,
    centers: ArrayLike,
    radii: ArrayLike,
    profile: RepulsiveProfile,
    robot_radius: float = 0.0,
) -> FloatArray:
    """``trace Hess phi = 4 k_a + sum_o 4 r'(beta_o) + 4 (beta_o + R_o^2) r''(beta_o)`` (docs/theory.md,
    "Derivatives and traces")."""
    _, beta, ra = _prepare(q, centers, radii, robot_radius)
    terms = 4.0 * profile.d1(beta) + 4.0 * (beta + ra**2) * profile.d2(beta)
    return 4.0 * k_a + np.sum(terms, axis=-1)


# -- robot-centred, per-row evaluation (the controller's view of docs/theory.md, "The model", from sensed data) ---
#
# In the frame of a robot at ``q`` every quantity is an offset: the goal offset ``g = q* - q`` and the
# obstacle offsets ``p_o = q_o - q``. Then ``q - q* = -g``, ``q - q_o = -p_o``, ``beta_o = |p_o|^2 - R_o^2``
# and, at the robot,
#
#     grad phi = -2 k_a g - sum_o 2 r'(beta_o) p_o
#     Hess phi =  2 k_a I + sum_o 2 r'(beta_o) I + 4 r''(beta_o) p_o p_o^T
#
# Each row (leading axes ``...``) carries its own obstacle table of ``K`` rows, a valid mask (padding rows
# contribute nothing) and its own gain.


def _local_inputs(
    goal_offset: ArrayLike,
    obstacle_offsets: ArrayLike,
    radii: ArrayLike,
    valid: ArrayLike | None,
    k_a: ArrayLike,
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_], FloatArray]:
    """Validated float arrays ``g (..., 2)``, ``p (..., K, 2)``, ``R (..., K)``, ``valid (..., K)``, ``k (...)``."""
    g = np.asarray(goal_offset, dtype=np.float64)
    p = np.asarray(obstacle_offsets, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    if g.shape[-1:] != (2,):
        raise ValueError(f"goal_offset has shape {g.shape}: must be (..., 2)")
    lead = g.shape[:-1]
    if p.ndim != g.ndim + 1 or p.shape[-1] != 2 or p.shape[:-2] != lead:
        raise ValueError(f"obstacle_offsets has shape {p.shape}: must be (..., K, 2) with ... = {lead}")
    table = p.shape[:-1]
    if r.shape != table:
        raise ValueError(f"radii has shape {r.shape}: must be (..., K) = {table}, one per obstacle row")
    if valid is None:
        mask = np.ones(table, dtype=bool)
    else:
        mask = np.asarray(valid, dtype=bool)
        if mask.shape != table:
            raise ValueError(f"valid has shape {mask.shape}: must be (..., K) = {table}")
    k = np.asarray(k_a, dtype=np.float64)
    try:
        k = np.broadcast_to(k, lead)
    except ValueError:
        raise ValueError(f"k_a has shape {k.shape}: must be a scalar or broadcast to {lead}") from None
    return g, p, r, mask, k


def local_betas(obstacle_offsets: ArrayLike, radii: ArrayLike) -> FloatArray:
    """``beta_o = |p_o|^2 - R_o^2`` from offsets ``p_o = q_o - q`` ``(..., K, 2)`` and radii ``(..., K)``.

    Returns
    -------
    ndarray, shape (..., K)
        ``> 0`` where the robot is outside obstacle row ``o`` (docs/theory.md, "The model").
    """
    p = np.asarray(obstacle_offsets, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    return np.einsum("...i,...i->...", p, p) - r * r


def _local_profile_terms(
    p: FloatArray, r: FloatArray, mask: NDArray[np.bool_], profile: RepulsiveProfile, order: int
) -> list[FloatArray]:
    """``r'(beta_o)`` (and ``r''`` when ``order == 2``) per row ``(..., K)``, zero on padding rows.

    The profile is evaluated only where a valid row is inside its zone (``beta < d``); ``r' = r'' = 0``
    elsewhere (docs/theory.md, "The repulsive profile"), and ``nan`` inside an obstacle as from the profile itself.
    """
    beta = local_betas(p, r)
    active = mask & ~(beta >= profile.d)  # keeps nan betas (so nan propagates) and beta <= 0 (inside)
    b = beta[active]
    out = []
    for derivative in (profile.d1, profile.d2)[:order]:
        term = np.zeros(beta.shape)
        term[active] = derivative(b)
        out.append(term)
    return out


def _local_grad(g: FloatArray, p: FloatArray, k: FloatArray, d1: FloatArray) -> FloatArray:
    """``grad phi = -2 k_a g - sum_o 2 r'(beta_o) p_o`` at the robot, ``(..., 2)``."""
    return -2.0 * k[..., None] * g - 2.0 * np.einsum("...k,...ki->...i", d1, p)


def _local_hess(p: FloatArray, k: FloatArray, d1: FloatArray, d2: FloatArray) -> FloatArray:
    """``Hess phi = (2 k_a + sum_o 2 r') I + sum_o 4 r'' p_o p_o^T`` at the robot, ``(..., 2, 2)``."""
    w = 4.0 * d2
    px, py = p[..., 0], p[..., 1]
    hxy = np.sum(w * px * py, axis=-1)
    diag = 2.0 * k + 2.0 * np.sum(d1, axis=-1)
    hess = np.empty((*hxy.shape, 2, 2))
    hess[..., 0, 0] = diag + np.sum(w * px * px, axis=-1)
    hess[..., 0, 1] = hxy
    hess[..., 1, 0] = hxy
    hess[..., 1, 1] = diag + np.sum(w * py * py, axis=-1)
    return hess


def local_grad_phi(
    goal_offset: ArrayLike,
    obstacle_offsets: ArrayLike,
    radii: ArrayLike,
    valid: ArrayLike | None,
    k_a: ArrayLike,
    profile: RepulsiveProfile,
) -> FloatArray:
    """``grad phi`` at the robot from its sensed data, one robot (row) per leading index.

    Equals ``grad_phi(q, q*, k_a, centres, radii, profile)`` with ``q* = q + g`` and centres ``q + p_o``
    of the valid rows (docs/theory.md, "The model" and "Derivatives and traces").

    Parameters
    ----------
    goal_offset : array, shape (..., 2)
        ``g = q* - q``.
    obstacle_offsets : array, shape (..., K, 2)
        ``p_o = q_o - q`` of every obstacle row.
    radii : array, shape (..., K)
        Inflated radii ``R_o = r_o + robot_radius``.
    valid : array of bool, shape (..., K), or None
        Rows that hold an obstacle; the others (padding) contribute nothing. None: every row.
    k_a : float or array, shape (...)
        Attractive gain, one for all rows or one per row.
    profile : RepulsiveProfile

    Returns
    -------
    ndarray, shape (..., 2)
        ``nan`` where the robot is inside a valid obstacle.
    """
    g, p, r, mask, k = _local_inputs(goal_offset, obstacle_offsets, radii, valid, k_a)
    (d1,) = _local_profile_terms(p, r, mask, profile, order=1)
    return _local_grad(g, p, k, d1)


def local_hess_phi(
    goal_offset: ArrayLike,
    obstacle_offsets: ArrayLike,
    radii: ArrayLike,
    valid: ArrayLike | None,
    k_a: ArrayLike,
    profile: RepulsiveProfile,
) -> FloatArray:
    """``Hess phi`` at the robot from its sensed data, shape ``(..., 2, 2)`` (arguments of
    :func:`local_grad_phi`; ``goal_offset`` only fixes the row shape, the Hessian does not depend on it)."""
    _, p, r, mask, k = _local_inputs(goal_offset, obstacle_offsets, radii, valid, k_a)
    d1, d2 = _local_profile_terms(p, r, mask, profile, order=2)
    return _local_hess(p, k, d1, d2)


def local_grad_hess_phi(
    goal_offset: ArrayLike,
    obstacle_offsets: ArrayLike,
    radii: ArrayLike,
    valid: ArrayLike | None,
    k_a: ArrayLike,
    profile: RepulsiveProfile,
) -> tuple[FloatArray, FloatArray]:
    """``(grad phi (..., 2), Hess phi (..., 2, 2))`` at the robot in one pass (the profile is evaluated once;
    arguments of :func:`local_grad_phi`)."""
    g, p, r, mask, k = _local_inputs(goal_offset, obstacle_offsets, radii, valid, k_a)
    d1, d2 = _local_profile_terms(p, r, mask, profile, order=2)
    return _local_grad(g, p, k, d1), _local_hess(p, k, d1, d2)


def _row_sums(rows: NDArray[np.intp], weights: FloatArray, n: int) -> FloatArray:
    """``out[i] = sum of weights[rows == i]``, shape ``(n,)``, float64."""
    return np.bincount(rows, weights=weights, minlength=n).astype(np.float64, copy=False)


def gathered_repulsion(
    q: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    valid: ArrayLike,
    profile: RepulsiveProfile,
    order: int,
    with_value: bool = False,
) -> tuple[NDArray[np.bool_], FloatArray, FloatArray, FloatArray]:
    """``r_S``, ``grad r_S`` and ``Hess r_S`` at points ``(B, 2)`` from a per-point obstacle table.

    The same sums as :func:`repulsive_potential`, :func:`repulsive_gradient` and :func:`repulsive_hessian`
    taken over the valid rows of ``centers`` ``(B, K, 2)`` / inflated ``radii`` ``(B, K)`` only; the profile
    is evaluated only where a row is inside its zone (``beta < d``; the other rows add exactly zero).

    Parameters
    ----------
    order : int
        Highest derivative wanted: 0 none, 1 the gradient, 2 and the Hessian (others come back empty).
    with_value : bool
        Also sum ``r_S`` (otherwise ``value`` is empty).

    Returns
    -------
    free : ndarray of bool, shape (B,)
        No valid row has ``beta <= 0``.
    value, gradient, hessian : ndarray, shapes (B,), (B, 2), (B, 2, 2)
        ``nan`` (derivatives) or ``+inf`` (value) at points that are not free.
    """
    c = np.asarray(centers, dtype=np.float64)
    return gathered_repulsion_xy(q, c[..., 0], c[..., 1], radii, valid, profile, order, with_value)


def gathered_repulsion_xy(
    q: ArrayLike,
    center_x: ArrayLike,
    center_y: ArrayLike,
    radii: ArrayLike,
    valid: ArrayLike,
    profile: RepulsiveProfile,
    order: int,
    with_value: bool = False,
) -> tuple[NDArray[np.bool_], FloatArray, FloatArray, FloatArray]:
    """:func:`gathered_repulsion` with the centre coordinates of the table given apart, ``(B, K)`` each
    (contiguous tables make the per-point arithmetic cheaper; the same operations, the same numbers)."""
    qa = np.asarray(q, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    mask = np.asarray(valid, dtype=bool)
    n = qa.shape[0]
    dx = qa[:, 0, None] - np.asarray(center_x, dtype=np.float64)
    dy = qa[:, 1, None] - np.asarray(center_y, dtype=np.float64)
    beta = dx * dx + dy * dy - r * r
    active = mask & (beta < profile.d)
    # the active entries in row-major order (np.nonzero's), taken from the flattened tables
    at = np.flatnonzero(active)
    rows = at // max(active.shape[1], 1)
    b = beta.ravel()[at]
    blocked = ~(np.isfinite(qa[:, 0]) & np.isfinite(qa[:, 1]))
    blocked[rows[b <= 0]] = True
    value = np.zeros(0)
    if with_value:
        value = _row_sums(rows, profile.value(np.where(b > 0, b, profile.d)), n)
        value[blocked] = np.inf
    grad = np.zeros((0, 2))
    hess = np.zeros((0, 2, 2))
    if order >= 1:
        b_safe = np.where(b > 0, b, profile.d)  # inside an obstacle: blocked, nan below
        d1 = profile.d1(b_safe)
        ex, ey = dx.ravel()[at], dy.ravel()[at]
        grad = np.stack(
            [
                _row_sums(rows, 2.0 * d1 * ex, n),
                _row_sums(rows, 2.0 * d1 * ey, n),
            ],
            axis=-1,
        )
        grad[blocked] = np.nan
        if order >= 2:
            w = 4.0 * profile.d2(b_safe)
            s1 = 2.0 * _row_sums(rows, d1, n)
            hxy = _row_sums(rows, w * ex * ey, n)
            hess = np.empty((n, 2, 2))
            hess[:, 0, 0] = s1 + _row_sums(rows, w * ex * ex, n)
            hess[:, 0, 1] = hxy
            hess[:, 1, 0] = hxy
            hess[:, 1, 1] = s1 + _row_sums(rows, w * ey * ey, n)
            hess[blocked] = np.nan
    return ~blocked, value, grad, hess
