"""The decentralized controller (8) as a policy: each agent's action from its own observation alone."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_formation
from rantzer_envs.core.formation import local_controller, local_goal_controller
from rantzer_envs.core.profile import FloatArray, RepulsiveProfile
from rantzer_envs.envs.formation.layout import FormationObsLayout
from rantzer_envs.envs.formation.v1.layout import FormationV1Layout
from rantzer_envs.scenes.model import FormationSpec
from rantzer_envs.validation import as_real, is_real

#: ``AnalyticFormationV1Policy``'s default cap of the attractive speed, in units of ``v_max``.
ATTRACTION_CAP = 4.0

__all__ = ["PAPER_GAIN_FACTOR", "AnalyticFormationPolicy", "AnalyticFormationV1Policy", "formation_gain"]


def formation_gain(spec: FormationSpec, gain: float | str = "paper", factor: float = PAPER_GAIN_FACTOR) -> float:
    """``k_f``: an explicit positive number, or ``"paper"`` = ``factor x`` bound (11) of the spec.

    Bound (11): ``k_f > 2 m2 N (N - 1) / sum_j |N_j|`` (docs/theory.md, "The gain bounds"), from
    :func:`rantzer_envs.core.bounds.gain_bound_formation`.
    """
    if isinstance(gain, str):
        if gain != "paper":
            raise ValueError(f"gain={gain!r}: must be 'paper' or a number > 0")
        factor = as_real(factor, "factor", minimum=0.0, strict=True)
        return factor * gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
    if not is_real(gain) or not np.isfinite(gain) or gain <= 0:
        raise ValueError(f"gain={gain!r}: must be 'paper' or a finite number > 0")
    return float(gain)


class AnalyticFormationPolicy:
    """Controller (8) ``u_i = -sum_{j in M_i} dV_ij/dq_i - d gamma_i/dq_i`` from one agent's observation.

    The velocity ``u_i`` is computed by :func:`rantzer_envs.core.formation.local_controller` from the
    decoded observation and returned as the action ``u_i / v_max``, norm-saturated to the unit disc (the
    env applies the same saturation).

    Parameters
    ----------
    layout : FormationObsLayout
        The env's observation layout (``env.layout``).
    k_f : float
        Formation gain.
    profile : RepulsiveProfile
        The spec's repulsion.
    robot_radius : float
        ``r_a``.
    v_max : float
        Speed of a unit action (the env's ``config.v_max``).
    """

    def __init__(
        self,
        layout: FormationObsLayout,
        k_f: float,
        profile: RepulsiveProfile,
        robot_radius: float,
        v_max: float,
    ) -> None:
        for name, value in (("k_f", k_f), ("robot_radius", robot_radius), ("v_max", v_max)):
            as_real(value, name, minimum=0.0, strict=True)
        self.layout = layout
        self.k_f = float(k_f)
        self.profile = profile
        self.robot_radius = float(robot_radius)
        self.v_max = float(v_max)

    @classmethod
    def from_env(
        cls, env: Any, gain: float | str = "paper", factor: float = PAPER_GAIN_FACTOR
    ) -> AnalyticFormationPolicy:
        """The policy for a ``formation_v0`` env (``gain``: a number, or ``"paper"`` = ``factor x`` (11))."""
        base = getattr(env, "unwrapped", env)
        cfg = base.config
        spec = cfg.spec
        k_f = formation_gain(spec, gain, factor)
        return cls(base.layout, k_f, spec.repulsion, spec.robot_radius, cfg.v_max)

    def velocity(self, obs: NDArray[np.floating]) -> FloatArray:
        """Controller (8) in length/time units, shape ``(..., 2)``, for observations ``(..., obs_dim)``."""
        local = self.layout.decode(obs)
        return local_controller(
            local.errors,
            local.neighbour_valid,
            local.sensed,
            local.sensed_valid,
            self.k_f,
            self.profile,
            self.robot_radius,
        )

    def predict(
        self,
        observation: NDArray[np.floating],
        state: tuple[NDArray[Any], ...] | None = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], tuple[NDArray[Any], ...] | None]:
        """SB3-style: actions ``(2,)`` for an observation ``(obs_dim,)``, ``(B, 2)`` for ``(B, obs_dim)``.

        The policy is deterministic and stateless; ``state`` is returned unchanged.
        """
        obs = np.asarray(observation)
        if obs.ndim not in (1, 2):
            raise ValueError(f"observation: shape {obs.shape}, must be (obs_dim,) or (batch, obs_dim)")
        action = self.velocity(obs) / self.v_max
        norm = np.sqrt(np.sum(action * action, axis=-1, keepdims=True))
        action = action / np.maximum(norm, 1.0)
        return action.astype(np.float32), state


class AnalyticFormationV1Policy:
    """``formation_v1``'s analytic policy: controller (8) plus the obstacle repulsion of section V plus the goal
    term ``k_g (q* + c_i - q_i)``, each agent from its own observation
    (:func:`rantzer_envs.core.formation.local_goal_controller`), returned as ``u_i / v_max`` scaled into the
    unit disc (the env's saturation). Needs ``observation="table"``.

    Parameters
    ----------
    layout : FormationV1Layout
        The env's observation layout (``env.layout``).
    k_f, k_g : float
        Formation and goal gains (``k_g`` unused without a goal field in the layout).
    profile : RepulsiveProfile
        The robots' repulsion (robot-robot and robot-obstacle).
    robot_radius, v_max : float
    attraction_cap : float or None
        The attractive part (formation and goal terms) is capped at ``attraction_cap * v_max`` before the
        repulsion is added (None: the pure controller). The default, :data:`ATTRACTION_CAP` ``= 4``, is the
        attraction the env's default time step is designed for (``formation_v0``'s ``default_dt``: a
        full-speed step stays below half the gap where the repulsion balances it); far from the goal the goal
        term alone exceeds it, and uncapped the robots step into contacts.
    """

    def __init__(
        self,
        layout: FormationV1Layout,
        k_f: float,
        k_g: float,
        profile: RepulsiveProfile,
        robot_radius: float,
        v_max: float,
        attraction_cap: float | None = ATTRACTION_CAP,
    ) -> None:
        layout.require("table", "AnalyticFormationV1Policy")
        as_real(k_g, "k_g", minimum=0.0)
        for name, value in (("k_f", k_f), ("robot_radius", robot_radius), ("v_max", v_max)):
            as_real(value, name, minimum=0.0, strict=True)
        self.layout = layout
        self.k_f, self.k_g = float(k_f), float(k_g)
        self.profile = profile
        self.robot_radius = float(robot_radius)
        self.v_max = float(v_max)
        if attraction_cap is not None:
            as_real(attraction_cap, "attraction_cap", minimum=0.0, strict=True)
        self.attraction_cap = None if attraction_cap is None else float(attraction_cap) * self.v_max

    @classmethod
    def from_env(
        cls,
        env: Any,
        gain: float | str = "paper",
        goal_gain: float | None = None,
        factor: float = PAPER_GAIN_FACTOR,
        attraction_cap: float | None = ATTRACTION_CAP,
    ) -> AnalyticFormationV1Policy:
        """The policy for a ``formation_v1`` parallel or batched env: ``k_f`` = ``gain`` (a number, or
        ``"paper"`` = ``factor x`` bound (11)); ``k_g`` = ``goal_gain`` or the env's ``goal_gain``."""
        base = getattr(env, "unwrapped", env)
        cfg = base.config
        spec = cfg.spec
        k_f = formation_gain(spec, gain, factor)
        k_g = cfg.goal_gain if goal_gain is None else goal_gain
        return cls(base.layout, k_f, k_g, spec.repulsion, spec.robot_radius, cfg.v_max, attraction_cap)

    def velocity(self, obs: NDArray[np.floating]) -> FloatArray:
        """The controller's velocity in length/time units, ``(..., 2)``, for observations ``(..., obs_dim)``."""
        f = self.layout.decode(obs)
        return local_goal_controller(
            f["errors"],
            f["neighbour_valid"],
            f["robots"],
            f["robots_valid"],
            f["obstacles"],
            f["obstacle_radius"],
            f["obstacles_valid"],
            f.get("goal"),
            self.k_f,
            self.k_g,
            self.profile,
            self.robot_radius,
            self.attraction_cap,
        )

    def __call__(self, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """Actions ``(..., 2)`` for observations ``(..., obs_dim)`` (e.g. the batched env's ``(B, N, D)``)."""
        action = self.velocity(obs) / self.v_max
        norm = np.sqrt(np.sum(action * action, axis=-1, keepdims=True))
        return (action / np.maximum(norm, 1.0)).astype(np.float32)

    def predict(
        self,
        observation: NDArray[np.floating],
        state: tuple[NDArray[Any], ...] | None = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], tuple[NDArray[Any], ...] | None]:
        """SB3-style: actions for observations ``(obs_dim,)`` or ``(batch, obs_dim)``; ``state`` unchanged."""
        return self(np.asarray(observation)), state
