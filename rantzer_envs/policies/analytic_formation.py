"""The decentralized controller (8) as a policy: each agent's action from its own observation alone."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.bounds import gain_bound_formation
from rantzer_envs.core.formation import local_controller
from rantzer_envs.core.profile import FloatArray, RepulsiveProfile
from rantzer_envs.envs.formation.layout import FormationObsLayout
from rantzer_envs.scenes.model import FormationSpec

#: Default multiple of bound (11) in the ``"paper"`` gain mode.
PAPER_GAIN_FACTOR = 1.1


def formation_gain(spec: FormationSpec, gain: float | str = "paper", factor: float = PAPER_GAIN_FACTOR) -> float:
    """``k_f``: an explicit positive number, or ``"paper"`` = ``factor x`` bound (11) of the spec.

    Bound (11): ``k_f > 2 m2 N (N - 1) / sum_j |N_j|`` (THEORY 4), from
    :func:`rantzer_envs.core.bounds.gain_bound_formation`.
    """
    if isinstance(gain, str):
        if gain != "paper":
            raise ValueError(f"gain={gain!r}: must be 'paper' or a number > 0")
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not np.isfinite(factor) or factor <= 0:
            raise ValueError(f"factor={factor!r}: must be a finite number > 0")
        return float(factor) * gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
    if isinstance(gain, bool) or not isinstance(gain, (int, float)) or not np.isfinite(gain) or gain <= 0:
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
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name}={value!r}: must be a finite number > 0")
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
