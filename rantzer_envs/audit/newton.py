"""Batched damped Newton solvers for ``grad phi_k = 0``: any critical point, or a local minimum.

Both work on ``B`` points at once, each with its own gain, and keep every iterate in free space.
Steps are capped at half the distance to the nearest obstacle surface so that an iterate never
jumps across an obstacle or a narrow gap.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.audit.field import SceneField
from rantzer_envs.core.flow import eigh_2x2
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.spatial import planar_norm

#: Convergence threshold on ``|grad phi|`` (docs/theory.md, "How the auditor computes it").
GRAD_TOL = 1e-8
#: Step lengths tried by the line search: ``1, 1/2, ..., 2^-(LEVELS-1)`` of the Newton step.
LEVELS = 16


@dataclass(frozen=True)
class NewtonResult:
    """Final points ``q`` ``(B, 2)``, ``converged`` ``(B,)`` and the final ``|grad phi|`` ``(B,)``."""

    q: FloatArray
    converged: NDArray[np.bool_]
    grad_norm: FloatArray


def surface_distance(field: SceneField, q: FloatArray) -> FloatArray:
    """Distance from ``q`` ``(B, 2)`` to the nearest inflated obstacle surface, ``(B,)`` (inf if none)."""
    return field.surface_distance(q)


def _tolerance(field: SceneField, q: FloatArray, k: FloatArray, grad_r: FloatArray | None = None) -> FloatArray:
    """``max(GRAD_TOL, 1e-13 x scale)``: float64 cannot cancel large terms below their rounding
    (``grad_r``: ``grad r_S(q)`` if already known)."""
    e = q - field.goal
    g = field.repulsive_gradient(q) if grad_r is None else grad_r
    scale = 2.0 * k * planar_norm(e) + planar_norm(g)
    return np.maximum(GRAD_TOL, 1e-13 * scale)


def _capped(step: FloatArray, cap: FloatArray) -> FloatArray:
    length = planar_norm(step)
    factor = np.where(length > cap, cap / np.maximum(length, 1e-300), 1.0)
    return step * factor[:, None]


def _backtrack(
    field: SceneField,
    qa: FloatArray,
    ka: FloatArray,
    step: FloatArray,
    merit: Callable[[FloatArray, FloatArray], FloatArray],
    base: FloatArray,
    slope: FloatArray,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Vectorised Armijo backtracking: the longest of ``t = 1, 1/2, ..., 2^-(LEVELS-1)`` whose trial
    point is free and satisfies ``merit(trial) <= base + t slope``.

    ``merit(points (n, 2), gains (n,)) -> (n,)``, ``+inf`` at points that are not free; ``base`` and
    ``slope`` ``(B,)``. Returns the new points ``(B, 2)``, the accepted ``t`` ``(B,)`` (0 where none) and
    the mask of accepted points.
    """
    ts = 0.5 ** np.arange(LEVELS, dtype=np.float64)
    n = qa.shape[0]
    first = np.zeros(n, dtype=np.intp)
    accepted = np.zeros(n, dtype=bool)
    # the full step first for every point, then the next three levels at once for the points it failed,
    # then all the others for the rest: the same choice as trying every level for every point, at a
    # fraction of the evaluations
    for levels in (slice(0, 1), slice(1, 4), slice(4, LEVELS)):
        todo = np.arange(n) if levels.start == 0 else np.flatnonzero(~accepted)
        if todo.size == 0:
            break
        tl = ts[levels]
        trial = qa[todo][None] + tl[:, None, None] * step[todo][None]
        flat = trial.reshape(-1, 2)
        gains = np.broadcast_to(ka[todo], (tl.size, todo.size)).reshape(-1)
        values = merit(flat, np.ascontiguousarray(gains))
        good = values.reshape(tl.size, -1) <= base[todo][None] + tl[:, None] * slope[todo][None]
        hit = good.any(axis=0)
        accepted[todo] = hit
        first[todo] = np.argmax(good, axis=0) + levels.start
    t = np.where(accepted, ts[first], 0.0)
    new_q = np.where(accepted[:, None], qa + t[:, None] * step, qa)
    return new_q, t, accepted


def _grad_merit(field: SceneField) -> Callable[[FloatArray, FloatArray], FloatArray]:
    return field.blocked_gradient_norm2


def newton_roots(field: SceneField, q0: ArrayLike, k: ArrayLike, *, max_iter: int = 80) -> NewtonResult:
    """Damped Newton on ``grad phi_k(q) = 0`` from ``q0`` ``(B, 2)``; ``k`` scalar or ``(B,)``.

    Merit ``|grad phi_k|^2`` with backtracking; converges to minima, saddles or maxima alike.
    """
    q = np.array(q0, dtype=np.float64, copy=True).reshape(-1, 2)
    kk = np.broadcast_to(np.asarray(k, dtype=np.float64), (q.shape[0],)).copy()
    _v, g, hess, grad_r = field.terms(q, kk)
    gn = planar_norm(g)
    converged = gn < _tolerance(field, q, kk, grad_r)
    active = ~converged & np.isfinite(gn)
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        qa, ka, ga = q[idx], kk[idx], g[idx]
        h = hess[idx]
        det = h[:, 0, 0] * h[:, 1, 1] - h[:, 0, 1] * h[:, 1, 0]
        scale = np.maximum(np.abs(h).max(axis=(1, 2)), 1e-300)
        singular = np.abs(det) < 1e-14 * scale**2
        reg = np.where(singular, 1e-7 * scale, 0.0)
        h = h + reg[:, None, None] * np.eye(2)
        step = np.asarray(-np.linalg.solve(h, ga[..., None])[..., 0], dtype=np.float64)
        step = _capped(step, 0.5 * surface_distance(field, qa))
        merit = np.einsum("bi,bi->b", ga, ga)
        new_q, _t, accepted = _backtrack(field, qa, ka, step, _grad_merit(field), merit, -1e-4 * merit)
        _v, new_g, hess[idx], new_grad_r = field.terms(new_q, ka)
        q[idx], g[idx] = new_q, new_g
        gn[idx] = planar_norm(new_g)
        done = gn[idx] < _tolerance(field, new_q, ka, new_grad_r)
        converged[idx] = done
        active[idx] = ~done & accepted
    return NewtonResult(q=q, converged=converged, grad_norm=gn)


def newton_minimize(
    field: SceneField,
    q0: ArrayLike,
    k: ArrayLike,
    *,
    max_iter: int = 100,
    radius: ArrayLike | None = None,
) -> NewtonResult:
    """Saddle-free damped Newton descent of ``phi_k`` from ``q0`` ``(B, 2)``.

    The Hessian's eigenvalues are replaced by their absolute values (floored), so the direction
    is always a descent direction and saddles repel; Armijo backtracking on ``phi_k``. Converged
    means ``|grad phi_k|`` below tolerance with a positive definite Hessian: a strict local minimum.
    With ``radius`` (scalar or ``(B,)``) a point that moves farther than that from its start is
    abandoned (not converged): the caller only wants a minimum near the start.
    """
    q = np.array(q0, dtype=np.float64, copy=True).reshape(-1, 2)
    start = q.copy()
    far = np.full(q.shape[0], np.inf) if radius is None else np.broadcast_to(radius, (q.shape[0],))
    kk = np.broadcast_to(np.asarray(k, dtype=np.float64), (q.shape[0],)).copy()
    value, g, hess, grad_r = field.terms(q, kk)
    gn = planar_norm(g)
    converged = np.zeros(q.shape[0], dtype=bool)
    active = np.isfinite(gn)
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        qa, ka, ga = q[idx], kk[idx], g[idx]
        w, v = eigh_2x2(hess[idx])
        at_min = (gn[idx] < _tolerance(field, qa, ka, grad_r[idx])) & (w[:, 0] > 0)
        converged[idx[at_min]] = True
        floor = np.maximum(1e-10 * np.abs(w).max(axis=1), 1e-300)
        aw = np.maximum(np.abs(w), floor[:, None])
        coords = np.einsum("bji,bj->bi", v, ga) / aw
        step = -np.einsum("bij,bj->bi", v, coords)
        step = _capped(step, 0.5 * surface_distance(field, qa))
        f0 = value[idx]
        slope = np.einsum("bi,bi->b", ga, step)
        new_q, _t, accepted = _backtrack(field, qa, ka, step, field.blocked_value, f0, 1e-4 * slope)
        moved = accepted & ~at_min
        q[idx[moved]] = new_q[moved]
        value[idx], g[idx], hess[idx], grad_r[idx] = field.terms(q[idx], ka)
        gn[idx] = planar_norm(g[idx])
        escaped = planar_norm(q[idx] - start[idx]) > far[idx]
        active[idx] = moved & ~escaped
    # final check for points that stopped moving (line search exhausted at the minimum)
    w_all = np.linalg.eigvalsh(hess)
    converged |= (gn < _tolerance(field, q, kk, grad_r)) & (w_all[:, 0] > 0)
    converged &= planar_norm(q - start) <= far
    return NewtonResult(q=q, converged=converged, grad_norm=gn)


def polish(field: SceneField, q0: ArrayLike, k: ArrayLike, *, iterations: int = 4) -> NewtonResult:
    """A few undamped Newton steps past the tolerance, each kept only if ``|grad phi|`` does not grow.

    Pins non-degenerate critical points to float64 accuracy so that copies found from different
    seeds coincide to far below the merge distance.
    """
    q = np.array(q0, dtype=np.float64, copy=True).reshape(-1, 2)
    kk = np.broadcast_to(np.asarray(k, dtype=np.float64), (q.shape[0],)).copy()
    g = field.gradient(q, kk)
    gn = planar_norm(g)
    for _ in range(iterations):
        h = field.hessian(q, kk)
        det = h[:, 0, 0] * h[:, 1, 1] - h[:, 0, 1] * h[:, 1, 0]
        ok = np.abs(det) > 1e-300
        if not ok.any():
            break
        step = np.zeros_like(q)
        step[ok] = -np.linalg.solve(h[ok], g[ok][..., None])[..., 0]
        trial = q + step
        free = field.free(trial)
        gt = np.full_like(trial, np.inf)
        gt[free] = field.gradient(trial[free], kk[free])
        gtn = planar_norm(gt)
        better = ok & free & (gtn <= gn)
        q[better], g[better], gn[better] = trial[better], gt[better], gtn[better]
    return NewtonResult(q=q, converged=gn < _tolerance(field, q, kk), grad_norm=gn)
