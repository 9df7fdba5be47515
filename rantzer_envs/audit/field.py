"""The single-robot potential of a scene with one gain per point, composed from the core's functions.

The auditor evaluates ``phi_k = k |q - q*|^2 + r_S`` for many points that each carry their own gain
``k`` (continuation in the gain, the trap-gain spectrum). The repulsive part and its derivatives
come from :mod:`rantzer_envs.core.navigation`; only the quadratic attraction is added here, and
``tests/audit/test_field.py`` checks the sum against the core's ``phi``, ``grad_phi`` and ``hess_phi``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.profile import FloatArray, RepulsiveProfile
from rantzer_envs.scenes.model import NavScene


@dataclass(frozen=True)
class SceneField:
    """``phi_k`` of a scene restricted to a subset of its obstacles.

    Obstacles whose repulsion zone does not reach a region contribute exactly zero there, so a
    field built from the obstacles near a region equals the full field on that region.

    Parameters
    ----------
    scene : NavScene
    subset : sequence of int, optional
        Obstacle indices to include (default: all).
    """

    scene: NavScene
    subset: tuple[int, ...] | None = None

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
        betas = self.scene.betas(q)
        qa = np.asarray(q)
        return np.all(betas > 0, axis=-1) if betas.shape[-1] else np.ones(qa.shape[:-1], dtype=bool)

    def repulsive(self, q: ArrayLike) -> FloatArray:
        """``r_S``, shape ``(...)``."""
        c, r, prof, rr = self._args()
        return ncore.repulsive_potential(q, c, r, prof, rr)

    def repulsive_gradient(self, q: ArrayLike) -> FloatArray:
        """``grad r_S``, shape ``(..., 2)``."""
        c, r, prof, rr = self._args()
        return ncore.repulsive_gradient(q, c, r, prof, rr)

    def repulsive_hessian(self, q: ArrayLike) -> FloatArray:
        """``Hess r_S``, shape ``(..., 2, 2)``."""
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

    def alignment_gain(self, q: ArrayLike) -> FloatArray:
        """``k(q) = -grad r_S . (q - q*) / (2 |q - q*|^2)``: the gain at which ``q`` would be critical."""
        e = np.asarray(q, dtype=np.float64) - self.goal
        g = self.repulsive_gradient(q)
        e2 = np.maximum(np.einsum("...i,...i->...", e, e), 1e-300)
        return -np.einsum("...i,...i->...", g, e) / (2.0 * e2)
