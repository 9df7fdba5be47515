"""Analytic navigation baselines for robots that cannot move sideways (docs/theory.md, "Robots that cannot move
sideways"): the offset point and gradient tracking, with the SB3 ``predict`` interface.

Both read observations in the **robot's frame** (the unicycle and diff-drive layout of RantzerNav: the goal
offset and the obstacle offsets rotated by ``-theta``, so the heading is ``e = (1, 0)`` and ``e_perp = (0, 1)``)
and return unicycle actions ``(v, omega)`` in units of ``(v_max, omega_max)``.

* :class:`OffsetPointPolicy`: the paper's controller ``u = -grad phi_l(p)`` at the point ``p = q + l e`` of
  the scene with radii inflated by ``l`` (:func:`rantzer_envs.scenes.offset.offset_scene`), and the feedback
  linearisation ``v = e . u``, ``omega = e_perp . u / l``, so that ``p' = u``. A command beyond the limits is
  scaled down as a whole (``p' = s u``, ``0 < s <= 1``, a positive time rescaling): the path of ``p`` is the
  gradient flow's path of the inflated scene, and the navigation guarantee, the gain bounds and the
  auditor's safe gain of that scene hold for ``p``.
* :class:`GradientTrackingPolicy`: ``v = k e . g``, ``omega = k angle(e, g)`` on ``g = -grad phi(q)`` at the
  robot, each clipped to its limit. ``phi`` does not increase along the motion, so the robot never reaches
  an obstacle in continuous time; where it converges it converges to a critical point of ``phi``, but its
  paths are not the gradient flow's, so the basins, and the auditor's safe gain, do not carry over.
"""

from __future__ import annotations

import abc
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR
from rantzer_envs.core.flow import sampled_flow_displacement, speed_rescaling
from rantzer_envs.core.kinematics import offset_point_hold
from rantzer_envs.core.navigation import local_grad_phi
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.policies.analytic_nav import check_policy_inputs, checked_gain, decode_rows, table_args
from rantzer_envs.policies.gains import Gain, scene_gain
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.offset import offset_scene
from rantzer_envs.validation import as_int, as_real

__all__ = ["GradientTrackingPolicy", "OffsetPointPolicy"]
Speed = Literal["gradient", "rescaled"]
Integrator = Literal["flow", "euler"]
#: Relative margin below the command limits of a shrunk exact hold (:meth:`OffsetPointPolicy.command`).
HOLD_SHRINK = 1e-3


class _RobotFramePolicy(abc.ABC):
    """Shared decoding of robot-frame observations and the gain per row."""

    def __init__(
        self,
        layout: NavObservationLayout,
        repulsion: RepulsiveProfile,
        k_a: float | ArrayLike,
        v_max: float,
        omega_max: float,
    ) -> None:
        check_policy_inputs(layout, repulsion, f"layout ({type(self).__name__} needs the obstacle table)")
        self.layout = layout
        self.repulsion = repulsion
        self.v_max = as_real(v_max, "v_max", minimum=0.0, strict=True)
        self.omega_max = as_real(omega_max, "omega_max", minimum=0.0, strict=True)
        self.k_a: float | NDArray[np.float64] = checked_gain(k_a)

    def _decode(self, obs: ArrayLike) -> tuple[dict[str, NDArray[Any]], NDArray[np.float64], bool]:
        fields, n, single = decode_rows(self.layout, obs)
        gains = np.broadcast_to(np.asarray(self.k_a, dtype=np.float64), (n,))
        return fields, gains, single

    @abc.abstractmethod
    def command(self, obs: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The commanded ``(v, omega)`` (length / time, rad / time), each ``(B,)`` (or scalars-as-``(1,)``)."""

    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """SB3-style: unicycle actions ``(2,)`` or ``(B, 2)`` ``float32`` in ``[-1, 1]^2``, ``state``
        unchanged. A row touching an obstacle (no gradient) gets the zero action."""
        del episode_start, deterministic  # memoryless and deterministic
        single = np.asarray(observation).ndim == 1
        v, omega = self.command(observation)
        a = np.stack([v / self.v_max, omega / self.omega_max], axis=-1)
        a = np.where(np.isfinite(a), a, 0.0)
        out = np.clip(a, -1.0, 1.0).astype(np.float32)
        return (out[0] if single else out), state


class OffsetPointPolicy(_RobotFramePolicy):
    """The paper's controller at the offset point ``p = q + l e(theta)``, feedback-linearised.

    Parameters
    ----------
    layout : NavObservationLayout
        Table mode, observations in the robot's frame.
    repulsion : RepulsiveProfile
    k_a : float or array of shape (B,)
        Attractive gain of the inflated scene (:meth:`for_scene` chooses it there).
    offset : float
        ``l > 0``.
    v_max, omega_max : float
        The action's units.
    speed : {"gradient", "rescaled"}
        ``"rescaled"``: ``u = -s grad phi_l`` with the positive scalar of
        :func:`rantzer_envs.core.flow.speed_rescaling` (speed ``v_max`` away from the goal, whatever the
        gain; the same paths of ``p``).
    slow_radius : float
        ``"rescaled"``: the distance of ``p`` to the goal below which it slows down, ``> 0``.
    dt : float or None
        The env's period: the command held for ``dt`` moves ``p`` by exactly the displacement the
        ``integrator`` gives (:func:`rantzer_envs.core.kinematics.offset_point_hold`), so that ``p`` samples
        the holonomic robot's sampled controller. None: the instantaneous linearisation, ``p' = u`` at the
        sampling instant.
    integrator : {"flow", "euler"}
        With ``dt``: ``"flow"`` (default), the displacement over ``dt`` of the saturated flow at ``p``
        (:func:`rantzer_envs.core.flow.sampled_flow_displacement`, ``substeps`` steps kept out of the
        inflated obstacles, as :class:`~rantzer_envs.policies.analytic_nav.AnalyticNavPolicy` does);
        ``"euler"``: ``dt u``, which can step ``p`` into an inflated obstacle near its surface.
    substeps : int
        Flow steps per period (``"flow"``).
    """

    def __init__(
        self,
        layout: NavObservationLayout,
        repulsion: RepulsiveProfile,
        k_a: float | ArrayLike,
        offset: float,
        v_max: float = 1.0,
        omega_max: float = 1.0,
        *,
        speed: Speed = "gradient",
        slow_radius: float = 0.1,
        dt: float | None = None,
        integrator: Integrator = "flow",
        substeps: int = 8,
    ) -> None:
        super().__init__(layout, repulsion, k_a, v_max, omega_max)
        if integrator not in ("flow", "euler"):
            raise ValueError(f"integrator={integrator!r}: must be 'flow' or 'euler'")
        self.integrator: Integrator = integrator
        self.substeps = as_int(substeps, "substeps", minimum=1)
        self.dt = None if dt is None else as_real(dt, "dt", minimum=0.0, strict=True)
        self.offset = as_real(offset, "offset", minimum=0.0, strict=True)
        if speed not in ("gradient", "rescaled"):
            raise ValueError(f"speed={speed!r}: must be 'gradient' or 'rescaled'")
        self.speed: Speed = speed
        self.slow_radius = as_real(slow_radius, "slow_radius", minimum=0.0, strict=True)

    @classmethod
    def for_scene(
        cls,
        scene: NavScene,
        layout: NavObservationLayout,
        offset: float,
        gain: Gain = "safe",
        *,
        factor: float = PAPER_GAIN_FACTOR,
        v_max: float = 1.0,
        omega_max: float = 1.0,
        speed: Speed = "gradient",
        slow_radius: float = 0.1,
        dt: float | None = None,
        integrator: Integrator = "flow",
    ) -> OffsetPointPolicy:
        """A policy for ``scene``, its gain chosen on the scene inflated by ``offset``
        (:func:`~rantzer_envs.scenes.offset.offset_scene`, which rejects an offset the scene does not allow)."""
        k_a = scene_gain(offset_scene(scene, offset), gain, factor)
        return cls(
            layout,
            scene.repulsion,
            k_a,
            offset,
            v_max,
            omega_max,
            speed=speed,
            slow_radius=slow_radius,
            dt=dt,
            integrator=integrator,
        )

    def velocity(self, obs: ArrayLike) -> NDArray[np.float64]:
        """``u = -grad phi_l(p)`` in the robot's frame, ``(B, 2)``: the goal and the obstacles seen from
        ``p = (l, 0)``, the radii inflated by ``l``."""
        fields, gains, _ = self._decode(obs)
        table = table_args(fields, self.offset)
        grad = local_grad_phi(*table, gains, self.repulsion)
        goal = table[0]
        if self.speed == "rescaled":
            grad = grad * speed_rescaling(goal, grad, speed=self.v_max, slow_radius=self.slow_radius)[:, None]
        return -grad

    def command(self, obs: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``v = u_x``, ``omega = u_y / l`` (robot frame), scaled as a whole into the limits; with ``dt``, the
        exact hold of the displacement ``dt u`` (shrunk until the command is within the limits)."""
        if self.dt is not None and self.integrator == "flow":
            s = self._flow_displacement(obs, self.dt)
        else:
            u = self.velocity(obs)
            u = np.where(np.isfinite(u), u, 0.0)
            if self.dt is None:
                v, omega = u[:, 0], u[:, 1] / self.offset
                return v * self._scale(v, omega), omega * self._scale(v, omega)
            s = u * self.dt
        # The hold is nearly linear in s, and |omega| shrinks a little less than s (arctan is concave): each
        # shrink aims HOLD_SHRINK below the limit, so two or three reach it.
        for _ in range(8):
            v, omega = offset_point_hold(s, self.offset, self.dt)
            scale = self._scale(v, omega)
            if np.all(scale == 1.0):
                break
            s = s * np.where(scale < 1.0, scale * (1.0 - HOLD_SHRINK), 1.0)[:, None]
        return v, omega

    def _flow_displacement(self, obs: ArrayLike, dt: float) -> NDArray[np.float64]:
        """The saturated flow's displacement of ``p`` over ``dt`` in the inflated scene, ``(B, 2)``."""
        fields, gains, _ = self._decode(obs)
        s = sampled_flow_displacement(
            *table_args(fields, self.offset),
            gains,
            self.repulsion,
            dt=dt,
            max_speed=self.v_max,
            substeps=self.substeps,
            slow_radius=self.slow_radius if self.speed == "rescaled" else None,
        )
        return np.where(np.isfinite(s), s, 0.0)

    def _scale(self, v: NDArray[np.float64], omega: NDArray[np.float64]) -> NDArray[np.float64]:
        ratio = np.maximum(np.abs(v) / self.v_max, np.abs(omega) / self.omega_max)
        return np.where(ratio > 1.0, 1.0 / np.maximum(ratio, 1.0), 1.0)


class GradientTrackingPolicy(_RobotFramePolicy):
    """``v = k e . g``, ``omega = k angle(e, g)`` on ``g = -grad phi`` at the robot (robot frame: ``e = (1, 0)``).

    Parameters
    ----------
    layout, repulsion, k_a, v_max, omega_max
        As :class:`OffsetPointPolicy` (``k_a`` of the scene itself).
    k : float
        Tracking gain, ``> 0``; ``v`` and ``omega`` are each clipped to their limits.
    forward_only : bool
        ``v >= 0`` (a robot that does not reverse turns towards ``g`` first).
    """

    def __init__(
        self,
        layout: NavObservationLayout,
        repulsion: RepulsiveProfile,
        k_a: float | ArrayLike,
        v_max: float = 1.0,
        omega_max: float = 1.0,
        *,
        k: float = 1.0,
        forward_only: bool = False,
    ) -> None:
        super().__init__(layout, repulsion, k_a, v_max, omega_max)
        self.k = as_real(k, "k", minimum=0.0, strict=True)
        self.forward_only = bool(forward_only)

    @classmethod
    def for_scene(
        cls,
        scene: NavScene,
        layout: NavObservationLayout,
        gain: Gain = "safe",
        *,
        factor: float = PAPER_GAIN_FACTOR,
        v_max: float = 1.0,
        omega_max: float = 1.0,
        k: float = 1.0,
        forward_only: bool = False,
    ) -> GradientTrackingPolicy:
        """A policy for ``scene`` with its gain (:func:`rantzer_envs.policies.gains.scene_gain`)."""
        k_a = scene_gain(scene, gain, factor)
        return cls(layout, scene.repulsion, k_a, v_max, omega_max, k=k, forward_only=forward_only)

    def command(self, obs: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(v, omega)``, each ``(B,)``: ``v = clip(k g_x)``, ``omega = clip(k atan2(g_y, g_x))``."""
        fields, gains, _ = self._decode(obs)
        g = -local_grad_phi(*table_args(fields), gains, self.repulsion)
        v = np.clip(self.k * g[:, 0], 0.0 if self.forward_only else -self.v_max, self.v_max)
        omega = np.clip(self.k * np.arctan2(g[:, 1], g[:, 0]), -self.omega_max, self.omega_max)
        return v, omega
