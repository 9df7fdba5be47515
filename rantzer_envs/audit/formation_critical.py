"""Critical points of a formation's potential ``phi`` modulo translation (docs/theory.md, "Formations", "Using the
auditor").

``phi`` (its gradient and Hessian from :mod:`rantzer_envs.core.formation`) is invariant under translating every
robot, so its critical points come in planes of translates and its Hessian has the two translation directions
``t_x = (1, 0, 1, 0, ...) / sqrt N``, ``t_y`` in its kernel. The search works on ``R^{2N}`` and reads everything
on the complement ``T^perp`` (``2N - 2`` dimensions): Newton steps solve ``H s = -g`` with robot 0 held (``g`` is always
orthogonal to ``T``), points are compared after centring, and a critical point is classified by the eigenvalues
of ``Q^T H Q`` with ``Q`` an orthonormal basis of ``T^perp``.

A **certified spurious minimum** is Newton-converged (``|grad phi|`` below the navigation auditor's tolerance),
away from ``Phi`` (some edge error above :data:`FORMATION_TOL` of the shortest edge) and has every eigenvalue of
``Q^T H Q`` positive (above :data:`EIG_TOL` of the largest in modulus).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse.linalg import MatrixRankWarning, spsolve

from rantzer_envs.audit.newton import GRAD_TOL, LEVELS
from rantzer_envs.core import formation as fcore
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import FormationSpec

#: A critical point is at the formation ``Phi`` when every edge error is below this fraction of the shortest edge.
FORMATION_TOL = 1e-6
#: Eigenvalues of the reduced Hessian within this fraction of the largest (in modulus) count as zero.
EIG_TOL = 1e-9
#: Two critical points are the same when their centred positions differ by less than this fraction of the
#: shortest edge (largest robot displacement).
MERGE_TOL = 1e-5


@dataclass(frozen=True)
class FormationCriticalPoint:
    """One critical point of ``phi``, centred (mean position 0).

    Attributes
    ----------
    q : ndarray, shape (N, 2)
    kind : str
        ``minimum``, ``saddle``, ``maximum`` or ``degenerate`` (a zero eigenvalue on ``T^perp``).
    eigenvalues : ndarray, shape (2N - 2,)
        Of ``Q^T Hess phi Q``, ascending.
    phi : float
    grad_norm : float
    formation_error : float
        Largest edge error ``|q_i - q_j - c_ij|``.
    at_formation : bool
        The point is in ``Phi`` (edge errors below :data:`FORMATION_TOL` of the shortest edge).
    """

    q: FloatArray
    kind: str
    eigenvalues: FloatArray
    phi: float
    grad_norm: float
    formation_error: float
    at_formation: bool

    @property
    def spurious_minimum(self) -> bool:
        """A certified spurious minimum: Newton-converged, positive definite on ``T^perp``, not in ``Phi``."""
        return self.kind == "minimum" and not self.at_formation

    def to_dict(self) -> dict[str, Any]:
        """The JSON mapping (``q`` as a list of ``[x, y]`` rows)."""
        return {
            "kind": self.kind,
            "spurious_minimum": self.spurious_minimum,
            "at_formation": self.at_formation,
            "q": self.q.tolist(),
            "eigenvalues": self.eigenvalues.tolist(),
            "phi": self.phi,
            "grad_norm": self.grad_norm,
            "formation_error": self.formation_error,
        }


def translation_complement(num_robots: int) -> FloatArray:
    """An orthonormal basis ``Q`` of ``T^perp`` in ``R^{2N}``, shape ``(2N, 2N - 2)``."""
    t = np.zeros((2 * num_robots, 2))
    t[0::2, 0] = t[1::2, 1] = 1.0 / np.sqrt(num_robots)
    full, _ = np.linalg.qr(np.concatenate([t, np.eye(2 * num_robots)], axis=1))
    return full[:, 2 : 2 * num_robots]


def _args(spec: FormationSpec, k_f: float) -> tuple[Any, ...]:
    return (spec.edge_array, spec.offset_array, k_f, spec.repulsion, spec.robot_radius, spec.sensing_range)


def formation_gradient(spec: FormationSpec, k_f: float, q: FloatArray) -> FloatArray:
    """``grad phi`` at ``q`` ``(..., N, 2)``, same shape (:func:`rantzer_envs.core.formation.grad_phi`)."""
    return fcore.grad_phi(q, *_args(spec, k_f))


def formation_hessian(spec: FormationSpec, k_f: float, q: FloatArray) -> FloatArray:
    """``Hess phi`` at ``q`` ``(..., N, 2)``, shape ``(..., 2N, 2N)`` (:func:`rantzer_envs.core.formation.hess_phi`)."""
    return fcore.hess_phi(q, *_args(spec, k_f))


def _free_gap(spec: FormationSpec, q: FloatArray) -> FloatArray:
    """Smallest ``|q_i - q_j| - 2 r_a`` per configuration, ``(B,)`` (negative on overlap)."""
    diff = fcore.pair_offsets(q)
    dist = np.sqrt(np.einsum("...i,...i->...", diff, diff)) + np.where(np.eye(q.shape[-2], dtype=bool), np.inf, 0.0)
    return np.min(dist, axis=(-2, -1)) - 2.0 * spec.robot_radius


def _tolerance(spec: FormationSpec, k_f: float, q: FloatArray, grad: FloatArray) -> FloatArray:
    """``max(GRAD_TOL, 1e-13 x scale)`` per configuration, scale the sizes of the attractive and repulsive parts."""
    rep = fcore.grad_phi(q, *_args(spec, 0.0))
    scale = np.linalg.norm((grad - rep).reshape(len(q), -1), axis=1) + np.linalg.norm(rep.reshape(len(q), -1), axis=1)
    return np.maximum(GRAD_TOL, 1e-13 * scale)


def block_newton_solve(hess: FloatArray, rhs: FloatArray, max_norm: float | None = None) -> FloatArray:
    """``s`` ``(B, m)`` with ``H s = rhs`` for ``hess`` ``(B, m, m)``: the ``B`` systems go to one sparse LU (SuperLU)
    as a block diagonal (``H`` is sparse: graph edges and sensed pairs; a batched dense solve is slower and, with a
    threaded BLAS on a loaded machine, much slower). Rows whose solution is not finite (or longer than
    ``max_norm``) fall back to least squares."""
    b, m = rhs.shape
    mat = sparse.block_diag([sparse.csc_matrix(h) for h in hess], format="csc")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MatrixRankWarning)
        sol = np.asarray(spsolve(mat, rhs.ravel())).reshape(b, m)
    bad = ~np.all(np.isfinite(sol), axis=1)
    if max_norm is not None:
        bad |= np.linalg.norm(sol, axis=1) > max_norm
    for k in np.flatnonzero(bad):
        sol[k] = np.linalg.lstsq(hess[k], rhs[k], rcond=None)[0]
    return sol


def _newton_steps(hess: FloatArray, grad: FloatArray) -> FloatArray:
    """Newton steps ``s`` ``(B, 2N)`` with ``H s = -g`` for ``hess`` ``(B, 2N, 2N)``, ``grad`` ``(B, 2N)``, centred.

    ``g`` is orthogonal to the translations ``T`` and ``H T = 0``, so the system is solved with robot 0's two
    coordinates deleted (``H`` with those rows and columns removed is nonsingular exactly when ``H`` is on
    ``T^perp``) and the step centred (:func:`block_newton_solve`).
    """
    b, m = grad.shape
    sol = block_newton_solve(hess[:, 2:, 2:], -grad[:, 2:])
    step = np.concatenate([np.zeros((b, 2)), sol], axis=1).reshape(b, -1, 2)
    return (step - step.mean(axis=1, keepdims=True)).reshape(b, m)


def damped_newton(
    q0: FloatArray,
    active: NDArray[np.bool_],
    gradient: Callable[[FloatArray], FloatArray],
    step: Callable[[FloatArray, FloatArray], FloatArray],
    free_gap: Callable[[FloatArray], FloatArray],
    tolerance: Callable[[FloatArray, FloatArray], FloatArray],
    *,
    max_iter: int,
    polish: int,
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """The formation auditors' batched damped Newton from ``q0`` ``(B, N, 2)`` (the rows ``active`` only).

    ``step(q, grad)`` is the Newton step (same shapes); each robot's move is capped at half ``free_gap(q)``
    ``(B,)`` so no iterate crosses a contact, Armijo backtracking on ``|g|^2`` over ``1, 1/2, ..., 2^-(LEVELS-1)``.
    Rows with ``|g| <= tolerance(q, g)`` are converged and get ``polish`` more full steps (kept only if ``|g|``
    does not grow) to reach the float64 floor. Returns ``q``, ``converged`` ``(B,)`` and ``|g|`` ``(B,)``.
    """
    q = np.array(q0, dtype=np.float64, copy=True)
    b = q.shape[0]
    ts = 0.5 ** np.arange(LEVELS)
    converged = np.zeros(b, dtype=bool)
    grad = gradient(q)
    gnorm = np.linalg.norm(grad.reshape(b, -1), axis=1)
    extra = np.zeros(b, dtype=np.int64)
    for _ in range(max_iter + polish):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        qa, ga = q[idx], grad[idx]
        s = step(qa, ga)
        move = np.max(np.linalg.norm(s, axis=-1), axis=-1)
        cap = 0.5 * np.maximum(free_gap(qa), 0.0)
        s *= np.where(move > cap, cap / np.maximum(move, 1e-300), 1.0)[:, None, None]
        base = gnorm[idx] ** 2
        done = np.zeros(idx.size, dtype=bool)
        polishing = converged[idx]
        for t in ts:
            todo = np.flatnonzero(~done)
            if todo.size == 0:
                break
            trial = qa[todo] + t * s[todo]
            gt = gradient(trial)
            mt = np.sum(gt.reshape(todo.size, -1) ** 2, axis=1)
            ok = (free_gap(trial) > 0) & np.isfinite(mt)
            ok &= np.where(polishing[todo], mt <= base[todo], mt <= (1.0 - 1e-4 * t) * base[todo])
            sel = todo[ok]
            q[idx[sel]], grad[idx[sel]] = trial[ok], gt[ok]
            gnorm[idx[sel]] = np.sqrt(mt[ok])
            done[sel] = True
            if np.all(polishing[todo]):
                break  # polishing tries the full step only
        tol = tolerance(q[idx], grad[idx])
        newly = ~converged[idx] & (gnorm[idx] <= tol)
        converged[idx[newly]] = True
        extra[idx[converged[idx]]] += 1
        stop = ~done | (extra[idx] > polish)
        active[idx[stop]] = False
    return q, converged, gnorm


def eigen_kind(eig: FloatArray) -> str:
    """``minimum``, ``saddle``, ``maximum`` or ``degenerate`` (an eigenvalue within :data:`EIG_TOL` of the largest
    in modulus) from ascending eigenvalues."""
    zero = EIG_TOL * max(float(np.max(np.abs(eig))), 1e-300)
    if np.any(np.abs(eig) <= zero):
        return "degenerate"
    if eig[0] > 0:
        return "minimum"
    if eig[-1] < 0:
        return "maximum"
    return "saddle"


@dataclass(frozen=True)
class FormationNewton:
    """Final configurations ``q`` ``(B, N, 2)``, ``converged`` ``(B,)``, final ``|grad phi|`` ``(B,)``."""

    q: FloatArray
    converged: NDArray[np.bool_]
    grad_norm: FloatArray


def newton_formation(
    spec: FormationSpec, k_f: float, starts: FloatArray, *, max_iter: int = 80, polish: int = 3
) -> FormationNewton:
    """Batched damped Newton on ``grad phi = 0`` modulo translation from ``starts`` ``(B, N, 2)``.

    Step: ``H s = -g`` solved with robot 0 held (:func:`_newton_steps`), then centred, each robot's move capped at half
    the smallest free gap so no iterate crosses a contact, Armijo backtracking on ``|g|^2`` over
    ``1, 1/2, ..., 2^-(LEVELS-1)``. Converged points get ``polish`` more full steps (kept only if
    ``|g|`` does not grow) to reach the float64 floor.
    """
    n = spec.num_robots

    def step(qa: FloatArray, ga: FloatArray) -> FloatArray:
        return _newton_steps(formation_hessian(spec, k_f, qa), ga.reshape(len(qa), -1)).reshape(len(qa), n, 2)

    q, converged, gnorm = damped_newton(
        starts,
        np.ones(len(starts), dtype=bool),
        lambda x: formation_gradient(spec, k_f, x),
        step,
        lambda x: _free_gap(spec, x),
        lambda x, g: _tolerance(spec, k_f, x, g),
        max_iter=max_iter,
        polish=polish,
    )
    return FormationNewton(q=q, converged=converged, grad_norm=gnorm)


def classify(spec: FormationSpec, k_f: float, q: FloatArray, grad_norm: float) -> FormationCriticalPoint:
    """Classify the converged critical point ``q`` ``(N, 2)`` by ``Q^T Hess phi Q``."""
    basis = translation_complement(spec.num_robots)
    eig = np.asarray(np.linalg.eigvalsh(basis.T @ formation_hessian(spec, k_f, q) @ basis), dtype=np.float64)
    kind = eigen_kind(eig)
    err = np.linalg.norm(fcore.edge_errors(q, spec.edge_array, spec.offset_array), axis=-1)
    shortest = float(np.min(np.linalg.norm(spec.offset_array, axis=1)))
    value = float(fcore.phi(q, *_args(spec, k_f)))
    return FormationCriticalPoint(
        q=q - q.mean(axis=0),
        kind=kind,
        eigenvalues=eig,
        phi=value,
        grad_norm=float(grad_norm),
        formation_error=float(np.max(err)),
        at_formation=bool(np.max(err) <= FORMATION_TOL * shortest),
    )


def merge_points(spec: FormationSpec, points: list[FormationCriticalPoint]) -> list[FormationCriticalPoint]:
    """Distinct points modulo translation (the first of each group kept), spurious minima first, then by ``phi``."""
    scale = MERGE_TOL * float(np.min(np.linalg.norm(spec.offset_array, axis=1)))
    kept: list[FormationCriticalPoint] = []
    for p in points:
        if all(np.max(np.linalg.norm(p.q - k.q, axis=1)) > scale for k in kept):
            kept.append(p)
    return sorted(kept, key=lambda p: (not p.spurious_minimum, p.at_formation, p.phi))


def solve_critical_points(spec: FormationSpec, k_f: float, seeds: FloatArray) -> list[FormationCriticalPoint]:
    """Newton from every seed ``(B, N, 2)``; the converged ends, classified and merged."""
    if len(seeds) == 0:
        return []
    result = newton_formation(spec, k_f, seeds)
    points = [classify(spec, k_f, result.q[i], float(result.grad_norm[i])) for i in np.flatnonzero(result.converged)]
    return merge_points(spec, points)
