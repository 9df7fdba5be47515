"""Single-robot potential ``phi = a + r_S`` and its derivatives (THEORY.md sections 1 and 3).

.. math::

    \\beta_o(q) = |q - q_o|^2 - R_o^2, \\quad a(q) = k_a |q - q^*|^2, \\quad
    \\varphi(q) = a(q) + \\sum_o r(\\beta_o(q)), \\quad u = -\\nabla\\varphi

with ``R_o = r_o + robot_radius``. All functions take points of shape ``(..., 2)``, obstacle centres
``(M, 2)`` and radii ``(M,)``, never mutate their inputs, and return finite values in free space.
Inside an obstacle ``phi`` is ``+inf`` and the derivatives are ``nan``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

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
    """``beta_o(q)`` for every obstacle, shape ``(..., M)`` (THEORY 1)."""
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
    """``trace Hess phi = 4 k_a + sum_o 4 r'(beta_o) + 4 (beta_o + R_o^2) r''(beta_o)`` (THEORY 3)."""
    _, beta, ra = _prepare(q, centers, radii, robot_radius)
    terms = 4.0 * profile.d1(beta) + 4.0 * (beta + ra**2) * profile.d2(beta)
    return 4.0 * k_a + np.sum(terms, axis=-1)
