"""The single-robot potential of a scene with one gain per point, composed from the core's functions.

The auditor evaluates ``phi_k = k |q - q*|^2 + r_S`` for many points that each carry their own gain
``k`` (continuation in the gain, the trap-gain spectrum). The repulsive part and its derivatives
come from :mod:`rantzer_envs.core.navigation`; only the quadratic attraction is added here, and
``tests/audit/test_audit_field.py`` checks the sum against the core's ``phi``, ``grad_phi`` and ``hess_phi``.

With a :class:`~rantzer_envs.scenes.spatial.ZoneIndex` every evaluation gathers, per point, only the
obstacles whose zones can contain it and applies the core's robot-centred ``local_*`` functions to
them: the same terms minus exact zeros (docs/theory.md, "Auditing by clusters"), at a cost that does
not grow with the number of obstacles of the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.profile import FloatArray, RepulsiveProfile
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.spatial import ZoneIndex


@dataclass(frozen=True)
class SceneField:
    """``phi_k`` of a scene restricted to a subset of its obstacles.

    Obstacles whose repulsion zone does not reach a region contribute exactly zero there, so a
    field built from the obstacles near a region equals the full field on that region.

    Parameters
    ----------
    scene : NavScene
    subset : sequence of int, optional
        Obstacle indices to include (default: all); only without ``index``.
    index : ZoneIndex, optional
        Evaluate each point with the obstacles the index lists for it (all obstacles of the scene
        whose zones can reach the point: exactly the full field).
    """

    scene: NavScene
    subset: tuple[int, ...] | None = None
    index: ZoneIndex | None = None

    def __post_init__(self) -> None:
        if self.index is not None and self.subset is not None:
            raise ValueError("SceneField: give subset or index, not both")

    def local_terms(
        self, q: ArrayLike, order: int, with_value: bool = False
    ) -> tuple[tuple[int, ...], np.ndarray, FloatArray, FloatArray, FloatArray]:
        """Leading shape and :func:`~rantzer_envs.core.navigation.gathered_repulsion_xy` of the points
        ``(..., 2)`` (flattened) with the obstacles the index lists for them."""
        assert self.index is not None
        qa = np.asarray(q, dtype=np.float64)
        lead = qa.shape[:-1]
        flat = qa.reshape(-1, 2)
        cx, cy, radii, valid = self.index.gather_xy(flat)
        free, value, grad, hess = ncore.gathered_repulsion_xy(
            flat, cx, cy, radii, valid, self.scene.repulsion, order, with_value
        )
        return lead, free, value, grad, hess

    def free_and_gradient(self, q: FloatArray) -> tuple[np.ndarray, FloatArray]:
        """``free(q)`` ``(B,)`` and ``grad r_S(q)`` ``(B, 2)`` in one pass (``nan`` where not free)."""
        if self.index is not None:
            _lead, free, _v, grad, _h = self.local_terms(q, 1)
            return free, grad
        free = self.free(q)
        grad = np.full(np.asarray(q).shape, np.nan)
        if free.any():
            grad[free] = self.repulsive_gradient(np.asarray(q)[free])
        return free, grad

    @property
    def centers(self) -> FloatArray:
        """Centres of the included obstacles, shape ``(M', 2)``."""
        c = self.scene.centers
        return c if self.subset is None else c[list(self.subset)].reshape(-1, 2)

    @property
    def radii(self) -> FloatArray:
        """Radii of the included obstacles, shape ``(M',)``."""
        r = self.scene.radii
        return r if self.subset is None else r[list(self.subset)]

    @property
    def goal(self) -> FloatArray:
        """``q*``, shape ``(2,)``."""
        return np.asarray(self.scene.goal, dtype=np.float64)

    def _args(self) -> tuple[FloatArray, FloatArray, RepulsiveProfile, float]:
        return (self.centers, self.radii, self.scene.repulsion, self.scene.robot_radius)

    def free(self, q: ArrayLike) -> np.ndarray:
        """True outside every (inflated) obstacle of the scene, shape ``(...)``."""
        if self.index is not None:
            qa = np.asarray(q, dtype=np.float64)
            return self.index.free(qa.reshape(-1, 2)).reshape(qa.shape[:-1])
        betas = self.scene.betas(q)
        qa = np.asarray(q)
        return np.all(betas > 0, axis=-1) if betas.shape[-1] else np.ones(qa.shape[:-1], dtype=bool)

    def surface_distance(self, q: FloatArray) -> FloatArray:
        """Distance from ``q`` ``(B, 2)`` to the nearest inflated obstacle surface, ``(B,)`` (inf if none)."""
        if self.index is not None:
            return self.index.surface_distance(q)
        scene = self.scene
        if not len(scene.obstacles):
            return np.full(q.shape[0], np.inf)
        diff = q[:, None, :] - scene.centers
        return np.asarray(np.min(np.linalg.norm(diff, axis=-1) - scene.inflated_radii, axis=-1))

    def repulsive(self, q: ArrayLike) -> FloatArray:
        """``r_S``, shape ``(...)``."""
        if self.index is not None:
            lead, _f, value, _g, _h = self.local_terms(q, 0, with_value=True)
            return value.reshape(lead)
        c, r, prof, rr = self._args()
        return ncore.repulsive_potential(q, c, r, prof, rr)

    def repulsive_gradient(self, q: ArrayLike) -> FloatArray:
        """``grad r_S``, shape ``(..., 2)``."""
        if self.index is not None:
            lead, _f, _v, grad, _h = self.local_terms(q, 1)
            return grad.reshape(*lead, 2)
        c, r, prof, rr = self._args()
        return ncore.repulsive_gradient(q, c, r, prof, rr)

    def repulsive_hessian(self, q: ArrayLike) -> FloatArray:
        """``Hess r_S``, shape ``(..., 2, 2)``."""
        if self.index is not None:
            lead, _f, _v, _g, hess = self.local_terms(q, 2)
            return hess.reshape(*lead, 2, 2)
        c, r, prof, rr = self._args()
        return ncore.repulsive_hessian(q, c, r, prof, rr)

    def value(self, q: ArrayLike, k: ArrayLike) -> FloatArray:
        """``phi_k(q)`` for points ``(..., 2)`` and gains broadcasting to ``(...)``."""
        e = np.asarray(q, dtype=np.float64) - self.goal
        return np.asarray(k) * np.einsum("...i,...i->...", e, e) + self.repulsive(q)

    def gradient(self, q: ArrayLike, k: ArrayLike) -> FloatArray:
        """``grad phi_k = 2 k (q - q*) + grad r_S``, shape ``(..., 2)``."""
        e = np.asarray(q, dtype=np.float64) - self.goal
        return 2.0 * np.asarray(k)[..., None] * e + self.repulsive_gradient(q)

    def hessian(self, q: ArrayLike, k: ArrayLike) -> FloatArray:
        """``Hess phi_k = 2 k I + Hess r_S``, shape ``(..., 2, 2)``."""
        return 2.0 * np.asarray(k)[..., None, None] * np.eye(2) + self.repulsive_hessian(q)

    def terms(self, q: FloatArray, k: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``phi_k``, ``grad phi_k``, ``Hess phi_k`` and ``grad r_S`` at points ``(B, 2)`` with gains ``(B,)``
        (one pass of the local kernel with an index; the same numbers as :meth:`value`, :meth:`gradient`,
        :meth:`hessian` and :meth:`repulsive_gradient`)."""
        e = np.asarray(q, dtype=np.float64) - self.goal
        kk = np.asarray(k)
        if self.index is None:
            grad_r = self.repulsive_gradient(q)
            return self.value(q, k), 2.0 * kk[..., None] * e + grad_r, self.hessian(q, k), grad_r
        _lead, _f, rep, grad_r, hess_r = self.local_terms(q, 2, with_value=True)
        value = kk * np.einsum("...i,...i->...", e, e) + rep
        return value, 2.0 * kk[..., None] * e + grad_r, 2.0 * kk[..., None, None] * np.eye(2) + hess_r, grad_r

    def blocked_value(self, q: FloatArray, k: FloatArray) -> FloatArray:
        """:meth:`value` where ``q`` is free, ``+inf`` elsewhere, ``(B,)``."""
        out = np.full(q.shape[0], np.inf)
        if self.index is None:
            free = self.free(q)
            if free.any():
                out[free] = self.value(q[free], k[free])
            return out
        _lead, free, rep, _g, _h = self.local_terms(q, 0, with_value=True)
        e = q[free] - self.goal
        out[free] = k[free] * np.einsum("...i,...i->...", e, e) + rep[free]
        return out

    def blocked_gradient_norm2(self, q: FloatArray, k: FloatArray) -> FloatArray:
        """``|grad phi_k|^2`` where ``q`` is free, ``+inf`` elsewhere, ``(B,)``."""
        out = np.full(q.shape[0], np.inf)
        free, grad_r = self.free_and_gradient(q)
        if free.any():
            g = 2.0 * k[free][..., None] * (q[free] - self.goal) + grad_r[free]
            out[free] = np.einsum("bi,bi->b", g, g)
        return out

    def gradient_and_hessian(self, q: FloatArray, k: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """:meth:`gradient` and :meth:`hessian` at points ``(B, 2)`` in one pass of the local kernel."""
        if self.index is None:
            return self.gradient(q, k), self.hessian(q, k)
        lead, _f, _v, grad, hess = self.local_terms(q, 2)
        kk = np.asarray(k)
        e = np.asarray(q, dtype=np.float64) - self.goal
        return (
            2.0 * kk[..., None] * e + grad.reshape(*lead, 2),
            2.0 * kk[..., None, None] * np.eye(2) + hess.reshape(*lead, 2, 2),
        )

    def alignment_gain(self, q: ArrayLike, grad_r: FloatArray | None = None) -> FloatArray:
        """``k(q) = -grad r_S . (q - q*) / (2 |q - q*|^2)``: the gain at which ``q`` would be critical
        (``grad_r``: ``grad r_S(q)`` if already known)."""
        e = np.asarray(q, dtype=np.float64) - self.goal
        g = self.repulsive_gradient(q) if grad_r is None else grad_r
        e2 = np.maximum(np.einsum("...i,...i->...", e, e), 1e-300)
        return -np.einsum("...i,...i->...", g, e) / (2.0 * e2)
