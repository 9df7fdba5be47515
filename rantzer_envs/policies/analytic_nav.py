"""The paper's analytic navigation controller ``u = -grad phi`` as an SB3-style policy for RantzerNav.

The gradient is computed from the observation alone (THEORY 1): the layout decodes the goal-relative vector
``q* - q`` and the sensed obstacle table (centres relative to the robot, radii already inflated by the robot
radius), and the core's :func:`rantzer_envs.core.navigation.grad_phi` is evaluated at ``q = 0`` in that
robot-centred frame. The sensing range of RantzerNav covers every active repulsion zone, so this equals
``-grad phi`` of the full scene. The action is ``u / v_max``, norm-saturated to the unit disc (as the env
does).

Gains: an explicit ``k_a``; ``"paper"`` = ``factor * M m1`` of the scene (bound (6), THEORY 4); ``"safe"`` =
:func:`rantzer_envs.audit.safe_policy_gain` ``(scene, margin=0.1)``. ``M m1`` depends on the scene, so a
policy is bound to one scene (:meth:`AnalyticNavPolicy.for_scene`, :meth:`AnalyticNavPolicy.for_env`), or to
one scene per batch row (:meth:`AnalyticNavPolicy.bind_rows`, :meth:`AnalyticNavPolicy.for_vector_env`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.navigation import grad_phi
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.envs.observation import NavObservationLayout
from rantzer_envs.scenes.model import NavScene, as_real

Gain = float | str
GAIN_MODES = ("paper", "safe")
_ORIGIN = np.zeros(2)


def scene_gain(scene: NavScene, gain: Gain, factor: float = 1.1) -> float:
    """``k_a`` for ``scene``: ``gain`` itself (a number > 0), ``factor * M m1`` (``"paper"``) or the auditor's
    safe gain (``"safe"``)."""
    if isinstance(gain, str):
        if gain == "paper":
            factor = as_real(factor, "factor", minimum=0.0, strict=True)
            bound = gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)
            if bound <= 0.0:
                raise ValueError(
                    f"gain='paper': scene {scene.name!r} has no obstacles, so M m1 = 0; give k_a"
                )
            return factor * bound
        if gain == "safe":
            try:
                from rantzer_envs.audit import safe_policy_gain  # type: ignore[attr-defined,unused-ignore]
            except ImportError as exc:
                raise ValueError(
                    "gain='safe': needs rantzer_envs.audit.safe_policy_gain (the auditor), which is not "
                    f"available ({exc}); use gain='paper' or a number"
                ) from None
            return float(safe_policy_gain(scene, margin=0.1))
        raise ValueError(f"gain={gain!r}: must be a number > 0 or one of {GAIN_MODES}")
    return as_real(gain, "gain", minimum=0.0, strict=True)


class AnalyticNavPolicy:
    """``u = -grad phi`` from RantzerNav observations, with the SB3 ``predict`` interface.

    Parameters
    ----------
    layout : NavObservationLayout
        The env's observation layout (table mode).
    repulsion : RepulsiveProfile
        ``k_r, c, d`` of the scene(s).
    k_a : float or array of shape (B,)
        Attractive gain; an array binds one gain per batch row.
    v_max : float
        The env's speed limit (the action is ``u / v_max``).
    """

    def __init__(
        self, layout: NavObservationLayout, repulsion: RepulsiveProfile, k_a: float | ArrayLike, v_max: float
    ) -> None:
        if not isinstance(layout, NavObservationLayout) or layout.mode != "table":
            raise ValueError(f"layout={layout!r}: must be a NavObservationLayout in 'table' mode")
        if not isinstance(repulsion, RepulsiveProfile):
            raise ValueError(f"repulsion={repulsion!r}: must be a RepulsiveProfile")
        self.layout = layout
        self.repulsion = repulsion
        self.v_max = as_real(v_max, "v_max", minimum=0.0, strict=True)
        self.k_a: float | NDArray[np.float64] = 0.0
        self.set_gain(k_a)

    def set_gain(self, k_a: float | ArrayLike) -> None:
        """Set one gain, or one per batch row ``(B,)``; every gain must be finite and > 0."""
        arr = np.asarray(k_a, dtype=np.float64)
        if arr.ndim > 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise ValueError(f"k_a={k_a!r}: must be a finite number > 0 or a 1-d array of them")
        self.k_a = float(arr) if arr.ndim == 0 else arr.copy()

    # -- construction from scenes and envs -------------------------------------------------------------------
    @classmethod
    def for_scene(
        cls,
        scene: NavScene,
        layout: NavObservationLayout,
        gain: Gain = "paper",
        *,
        factor: float = 1.1,
        v_max: float = 1.0,
    ) -> AnalyticNavPolicy:
        """A policy for ``scene`` with gain mode ``gain`` (see :func:`scene_gain`)."""
        return cls(layout, scene.repulsion, scene_gain(scene, gain, factor), v_max)

    @classmethod
    def for_env(cls, env: Any, gain: Gain = "paper", *, factor: float = 1.1) -> AnalyticNavPolicy:
        """A policy for a single RantzerNav env's current scene (after ``reset``), its layout and ``v_max``.

        With random scenes and a scene-dependent gain, rebind after each reset (:meth:`bind_scene`).
        """
        base = env.unwrapped
        if base.scene is None:
            raise ValueError("env: reset the env first; the policy binds to its current scene")
        return cls.for_scene(base.scene, base.layout, gain, factor=factor, v_max=base.config.v_max)

    @classmethod
    def for_vector_env(cls, env: Any, gain: Gain = "paper", *, factor: float = 1.1) -> AnalyticNavPolicy:
        """A policy with one gain per row of a batched RantzerNav env (call after ``reset``).

        With random scenes and a scene-dependent gain, call :meth:`bind_rows` again for the rows that were
        auto-reset (``env.scene_at(i)``).
        """
        base = env.unwrapped
        scenes = [base.scene_at(i) for i in range(base.num_envs)]
        policy = cls(base.layout, scenes[0].repulsion, 1.0, base.config.v_max)
        policy.bind_rows(scenes, gain, factor=factor)
        return policy

    def bind_scene(self, scene: NavScene, gain: Gain, *, factor: float = 1.1) -> None:
        """Bind a single scene's gain (its repulsion must be the policy's)."""
        self._check_repulsion(scene)
        self.set_gain(scene_gain(scene, gain, factor))

    def bind_rows(
        self, scenes: Sequence[NavScene], gain: Gain, *, factor: float = 1.1, rows: ArrayLike | None = None
    ) -> None:
        """One gain per batch row from one scene per row; with ``rows``, only those rows are updated."""
        for scene in scenes:
            self._check_repulsion(scene)
        gains = np.array([scene_gain(s, gain, factor) for s in scenes], dtype=np.float64)
        if rows is None:
            self.set_gain(gains)
            return
        idx = np.asarray(rows, dtype=np.intp).reshape(-1)
        if not isinstance(self.k_a, np.ndarray):
            raise ValueError("rows: the policy has a single gain; bind every row first")
        if idx.shape != gains.shape:
            raise ValueError(f"rows: {idx.size} rows given for {gains.size} scenes")
        k_a = self.k_a.copy()
        k_a[idx] = gains
        self.set_gain(k_a)

    def _check_repulsion(self, scene: NavScene) -> None:
        if scene.repulsion != self.repulsion:
            raise ValueError(
                f"scene {scene.name!r}: repulsion {scene.repulsion} differs from the policy's "
                f"{self.repulsion}"
            )

    # -- the controller --------------------------------------------------------------------------------------
    def velocity(self, obs: ArrayLike) -> NDArray[np.float64]:
        """``u = -grad phi`` at the robot, from observations ``(obs_dim,)`` or ``(B, obs_dim)``."""
        o = np.asarray(obs, dtype=np.float64)
        single = o.ndim == 1
        rows = o.reshape(1, -1) if single else o
        if rows.ndim != 2:
            raise ValueError(f"obs: must have shape (obs_dim,) or (B, obs_dim), got {o.shape}")
        fields = self.layout.decode(rows)
        n = rows.shape[0]
        gains = np.asarray(self.k_a, dtype=np.float64)
        if gains.ndim == 0:
            gains = np.full(n, float(gains))
        if gains.shape != (n,):
            raise ValueError(f"obs: {n} rows for a policy bound to {gains.shape[0]} rows")
        if n == 1:
            valid = fields["obstacle_valid"][0]
            u = -grad_phi(
                _ORIGIN,
                fields["goal"][0],
                float(gains[0]),
                fields["obstacle_offset"][0][valid],
                fields["obstacle_radius"][0][valid],
                self.repulsion,
                0.0,
            )
            return u if single else u[None]
        return self._batched_velocity(fields, gains)

    def _batched_velocity(
        self, fields: dict[str, NDArray[Any]], gains: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``-grad phi`` of every row at once, ``(B, 2)``: ``grad_phi`` with per-row obstacle tables.

        ``grad phi(0) = -2 k_a (q* - q) - sum_o 2 r'(beta_o) (q_o - q)`` with ``beta_o = |q_o - q|^2 - R_o^2``
        (THEORY 1, 3), ``r'`` from the core's profile; padding rows get ``beta = d`` where ``r' = 0``.
        ``tests/policies/test_analytic_nav.py`` checks it against ``grad_phi`` row by row.
        """
        offset = fields["obstacle_offset"]
        beta = np.einsum("bki,bki->bk", offset, offset) - fields["obstacle_radius"] ** 2
        beta = np.where(fields["obstacle_valid"], beta, self.repulsion.d)
        d1 = self.repulsion.d1(beta)
        grad = -2.0 * gains[:, None] * fields["goal"] - 2.0 * np.einsum("bk,bki->bi", d1, offset)
        return -grad

    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """SB3-style: actions ``(2,)`` or ``(B, 2)`` ``float32`` in the unit disc, and ``state`` unchanged."""
        del episode_start, deterministic  # memoryless and deterministic
        a = self.velocity(observation) / self.v_max
        norm = np.linalg.norm(a, axis=-1, keepdims=True)
        a = np.where(norm > 1.0, a / np.maximum(norm, 1e-300), a)
        if not np.all(np.isfinite(a)):
            raise ValueError("observation: the potential gradient is not finite (robot inside an obstacle?)")
        return a.astype(np.float32), state
