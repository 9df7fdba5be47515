"""A rotation-equivariant actor-critic for RantzerNav table observations (``policy: GoalFramePolicy``).

RantzerNav is symmetric under rotations about the robot: rotating the goal offset and every obstacle offset
by ``R`` rotates the right action by ``R``. An ``MlpPolicy`` has to learn that symmetry from data (and, with
a memoryless policy, learns it badly: it hovers short of the goal and stalls in front of obstacles).
:class:`GoalFramePolicy` builds it in:

* :class:`GoalFrameFeatures` expresses the observation in the **goal frame** (first axis ``u = (q* - q) /
  |q* - q|``, second axis ``u`` turned by +90 degrees): the goal distance and, per sensed obstacle, its
  along/lateral offset, inflated radius, surface distance and direction. These features are invariant.
* The Gaussian action distribution lives in the goal frame too; :class:`GoalFrameGaussian` rotates samples
  and the mode into the world frame and rotates world actions back for ``log_prob``. A rotation has unit
  Jacobian, so log-probabilities and entropies are exact.

The policy reads raw observations (do not normalise them: the features are already on unit scales), so a
checkpoint acts on ``gymnasium.make("RantzerNav-v0")`` or ``gymnasium.make("RantzerNav-v1")`` observations as
they are. The observation layout (:class:`~rantzer_envs.envs.nav.layout.NavObservationLayout`: ``K`` and whether
the four wall rows of version 1 follow the obstacle rows) is read off the bounds of the observation space, which
the zip stores, or given as ``layout``. Only ``observation_mode="table"`` is supported, with any ``max_obstacles``;
version 1 wall rows become features of their own (masked like the obstacle rows).
"""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from rantzer_envs.envs.nav.layout import WALL_NAMES, NavObservationLayout
from rantzer_envs.sb3.frame_dist import GoalFrameGaussian, RadialTanhGaussian, to_goal, to_world

__all__ = [
    "GoalFrameFeatures",
    "GoalFrameGaussian",
    "GoalFramePolicy",
    "RadialTanhGaussian",
    "goal_frame",
    "table_layout",
    "to_goal",
    "to_world",
]

#: Features per obstacle row: valid, along, lateral, radius, surface distance, along / |o|, lateral / |o|.
ROW_FEATURES = 7
#: Features per wall row (version 1): valid, along, lateral, distance, along / distance, lateral / distance.
WALL_FEATURES = 6
#: Features of the goal: min(d, 1), min(d, 5) / 5, log(d + 0.01).
GOAL_FEATURES = 3
_EPS = 1e-6
_WALLS = len(WALL_NAMES)


def _table_size(observation_space: spaces.Space) -> int:
    """``K`` of a RantzerNav-v0 table observation space ``(2 + 4 K,)``; anything else is a ``ValueError``.

    The ``valid`` column of every row must be bounded by ``[0, 1]``: a RantzerNav-v1 table (``2 + 4 K + 12``
    floats, wall rows of 3 after the obstacle rows) may have a length ``2 + 4 K'`` too, and is never decoded
    as ``K'`` obstacle rows (:func:`table_layout` recognises it first).
    """
    shape = getattr(observation_space, "shape", None)
    if not isinstance(observation_space, spaces.Box) or shape is None or len(shape) != 1 or (shape[0] - 2) % 4:
        raise ValueError(
            f"observation_space={observation_space!r}: GoalFramePolicy needs a RantzerNav-v0 table observation, "
            "a Box of shape (2 + 4 K,) (observation_mode='table')"
        )
    valid_low, valid_high = observation_space.low[5::4], observation_space.high[5::4]
    if not (np.all(valid_low == 0.0) and np.all(valid_high == 1.0)):
        raise ValueError(
            f"observation_space of shape {tuple(shape)}: GoalFramePolicy needs a RantzerNav table observation "
            "(observation_mode='table'); these bounds are neither the version 0 table (rows dx, dy, radius, valid) "
            "nor the version 1 table with its wall rows (a lidar observation?)"
        )
    return (shape[0] - 2) // 4


def _matches_table(observation_space: spaces.Box, k: int, walls: bool) -> bool:
    """Whether the bounds are those of a table of ``k`` obstacle rows (and the wall rows with ``walls``)."""
    low, high = observation_space.low, observation_space.high
    end = 2 + 4 * k
    if low.shape != (end + (3 * _WALLS if walls else 0),) or k < 1:
        return False
    rows_low, rows_high = low[2:end].reshape(k, 4), high[2:end].reshape(k, 4)
    reach = rows_high[:, 0]
    ok = bool(
        np.all(reach > 0)
        and np.all(rows_low[:, 0:2] == -reach[:, None])
        and np.all(rows_high[:, 1:3] == reach[:, None])
        and np.all(rows_low[:, 2:4] == 0.0)
        and np.all(rows_high[:, 3] == 1.0)
    )
    if ok and walls:
        w_low, w_high = low[end:].reshape(_WALLS, 3), high[end:].reshape(_WALLS, 3)
        bound = w_high[:, 0]
        ok = bool(
            np.all(bound > 0)
            and np.all(w_low[:, 0:2] == -bound[:, None])
            and np.all(w_high[:, 1] == bound)
            and np.all(w_low[:, 2] == 0.0)
            and np.all(w_high[:, 2] == 1.0)
        )
    return ok


def table_layout(
    observation_space: spaces.Space, layout: NavObservationLayout | dict[str, Any] | None = None
) -> NavObservationLayout:
    """The table layout of a RantzerNav observation space: ``layout`` if given (checked against the space),
    else read off the bounds (version 0: ``2 + 4 K`` floats; version 1: ``2 + 4 K + 12``, the wall rows).

    A lidar layout, a space of neither shape or bounds, or a given layout that disagrees with the space is a
    ``ValueError``.
    """
    shape = getattr(observation_space, "shape", None)
    if not isinstance(observation_space, spaces.Box) or shape is None or len(shape) != 1:
        raise ValueError(
            f"observation_space={observation_space!r}: GoalFramePolicy needs a RantzerNav table observation, "
            "a 1-D Box (observation_mode='table')"
        )
    if layout is not None:
        if isinstance(layout, dict):
            layout = NavObservationLayout(**layout)
        if not isinstance(layout, NavObservationLayout):
            raise ValueError(f"layout={layout!r}: must be a NavObservationLayout or a mapping of its fields")
        layout.require("table", "GoalFramePolicy (goal-frame features of the obstacle table)")
        if not _matches_table(observation_space, layout.max_obstacles, layout.walls):
            raise ValueError(
                f"layout={layout!r}: does not describe the observation space of shape {tuple(shape)} "
                f"(a table of {layout.size} floats with these bounds)"
            )
        return layout
    if shape[0] >= 2 + 3 * _WALLS + 4 and (shape[0] - 2 - 3 * _WALLS) % 4 == 0:
        k = (shape[0] - 2 - 3 * _WALLS) // 4
        if _matches_table(observation_space, k, walls=True):
            return NavObservationLayout("table", max_obstacles=k, walls=True)
    return NavObservationLayout("table", max_obstacles=_table_size(observation_space))


def wall_sign(obs: th.Tensor, u: th.Tensor, k: int) -> th.Tensor:
    """The mirror sign with wall rows (version 1): ``-1`` where the nearest sensed thing (obstacle row 0 by
    surface distance ``|o| - R``, or a sensed wall by distance) lies right of the goal direction, else ``+1``."""
    n = obs.shape[0]
    ox, oy, radius, valid = obs[:, 2], obs[:, 3], obs[:, 4], obs[:, 5] > 0.5
    walls = obs[:, 2 + 4 * k : 2 + 4 * k + 3 * _WALLS].reshape(n, _WALLS, 3)
    wx, wy, wvalid = walls[:, :, 0], walls[:, :, 1], walls[:, :, 2] > 0.5
    big = th.full_like(ox, 1e9)
    obstacle_gap = th.where(valid, th.sqrt(ox * ox + oy * oy) - radius, big)
    wall_gap = th.where(wvalid, th.sqrt(wx * wx + wy * wy), th.full_like(wx, 1e9))
    best_wall_gap, best = wall_gap.min(dim=1)
    bx = th.gather(wx, 1, best[:, None])[:, 0]
    by = th.gather(wy, 1, best[:, None])[:, 0]
    use_wall = best_wall_gap < obstacle_gap
    x, y = th.where(use_wall, bx, ox), th.where(use_wall, by, oy)
    lateral = -x * u[:, 1] + y * u[:, 0]
    sensed = valid | wvalid.any(dim=1)
    return th.where(sensed & (lateral < 0), -1.0, 1.0).to(obs.dtype)


def goal_frame(obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """Goal distance ``d`` ``(B,)`` and the goal-frame axis ``u`` ``(B, 2)`` (``(1, 0)`` at the goal)."""
    g = obs[:, 0:2]
    d = th.linalg.vector_norm(g, dim=1)
    safe = d > _EPS
    u = th.where(safe[:, None], g / th.clamp(d, min=_EPS)[:, None], th.tensor([1.0, 0.0], dtype=obs.dtype))
    return d, u


def lateral_sign(obs: th.Tensor, u: th.Tensor) -> th.Tensor:
    """``-1`` where the nearest sensed obstacle lies right of the goal direction, else ``+1`` ``(B,)``.

    Row 0 of the table is the nearest sensed obstacle (rows are sorted, unused rows are zero).
    """
    lateral = -obs[:, 2] * u[:, 1] + obs[:, 3] * u[:, 0]
    return th.where((obs[:, 5] > 0.5) & (lateral < 0), -1.0, 1.0).to(obs.dtype)


def _goal_range(value: object) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value >= 5.0 and value < float("inf")):
        raise ValueError(f"goal_range={value!r}: must be None or a finite number >= 5 (length units)")
    return float(value)


class GoalFrameFeatures(BaseFeaturesExtractor):
    """Rotation-invariant features of a RantzerNav table observation, ``3 + 7 K`` of them (``+ 6 x 4`` with walls).

    Goal: ``min(d, 1)``, ``min(d, 5) / 5``, ``log(d + 0.01)``; with ``goal_range`` the last one is
    ``log(min(d, goal_range) + 0.01)``, so that goals farther than ``goal_range`` all look alike (a policy
    trained in small arenas then meets no goal distance it has not seen, e.g. in the 80 x 80 ``forest``).
    Per row (zero for unused rows): ``valid``, the goal-frame offset ``(a, b)`` of the obstacle centre, the
    inflated radius ``R``, the surface distance ``|o| - R`` and the direction ``(a, b) / |o|``. Per wall row
    (version 1, zero when the wall is not sensed): ``valid``, the goal-frame offset of the nearest wall point,
    its distance and direction.

    With ``mirror=True`` the frame is also reflected so that the nearest sensed obstacle lies on the left
    (``b >= 0``): the features are then invariant to reflections about the goal direction too. With wall rows
    the nearest of obstacle row 0 and the sensed walls decides (:func:`wall_sign`).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        mirror: bool = False,
        layout: NavObservationLayout | dict[str, Any] | None = None,
        goal_range: float | None = None,
    ) -> None:
        table = table_layout(observation_space, layout)
        k = table.max_obstacles
        super().__init__(
            observation_space, GOAL_FEATURES + ROW_FEATURES * k + (WALL_FEATURES * _WALLS if table.walls else 0)
        )
        self.layout = table
        self.max_obstacles = k
        self.mirror = bool(mirror)
        self.goal_range = _goal_range(goal_range)

    def frame_sign(self, obs: th.Tensor, u: th.Tensor) -> th.Tensor:
        """The reflection of the mirrored frame ``(B,)`` (``+1``: none)."""
        if self.layout.walls:
            return wall_sign(obs, u, self.max_obstacles)
        return lateral_sign(obs, u)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        obs = observations.reshape(observations.shape[0], -1)
        d, u = goal_frame(obs)
        n, k = obs.shape[0], self.max_obstacles
        rows = obs[:, 2 : 2 + 4 * k].reshape(n, k, 4)
        ox, oy, radius, valid = rows.unbind(dim=2)
        ux, uy = u[:, 0:1], u[:, 1:2]
        along = ox * ux + oy * uy
        lateral = -ox * uy + oy * ux
        sign = self.frame_sign(obs, u)[:, None] if self.mirror else None
        if sign is not None:
            lateral = lateral * sign
        dist = th.sqrt(ox * ox + oy * oy + _EPS * _EPS)
        row = th.stack((valid, along, lateral, radius, dist - radius, along / dist, lateral / dist), dim=2)
        row = row * valid[:, :, None]
        far = d if self.goal_range is None else th.clamp(d, max=self.goal_range)
        goal = th.stack((th.clamp(d, max=1.0), th.clamp(d, max=5.0) / 5.0, th.log(far + 0.01)), dim=1)
        parts = [goal, row.reshape(n, -1)]
        if self.layout.walls:
            wx, wy, wvalid = obs[:, 2 + 4 * k :].reshape(n, _WALLS, 3).unbind(dim=2)
            w_along = wx * ux + wy * uy
            w_lateral = -wx * uy + wy * ux
            if sign is not None:
                w_lateral = w_lateral * sign
            w_dist = th.sqrt(wx * wx + wy * wy + _EPS * _EPS)
            wall = th.stack((wvalid, w_along, w_lateral, w_dist, w_along / w_dist, w_lateral / w_dist), dim=2)
            parts.append((wall * wvalid[:, :, None]).reshape(n, -1))
        return th.cat(parts, dim=1)


class FramedActorCriticPolicy(ActorCriticPolicy):
    """An actor-critic whose action distribution is built from the observation as well as the latent (a frame
    read from the observation): ``forward``, ``evaluate_actions`` and ``get_distribution`` all go through the
    subclass's ``_distribution(obs, latent_pi)``."""

    @abc.abstractmethod
    def _distribution(self, obs: th.Tensor, latent_pi: th.Tensor) -> GoalFrameGaussian:
        """The action distribution of ``obs`` from the actor's latent ``latent_pi``."""

    def _latents(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        features = self.extract_features(obs)
        assert isinstance(features, th.Tensor)
        return self.mlp_extractor(features)

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._distribution(obs, latent_pi)
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        return actions.reshape((-1, *self.action_space.shape)), self.value_net(latent_vf), log_prob  # type: ignore[misc]

    def evaluate_actions(self, obs: Any, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._distribution(obs, latent_pi)
        return self.value_net(latent_vf), distribution.log_prob(actions), distribution.entropy()

    def get_distribution(self, obs: Any) -> GoalFrameGaussian:
        latent_pi, _ = self._latents(obs)
        return self._distribution(obs, latent_pi)


class GoalFramePolicy(FramedActorCriticPolicy):
    """``ActorCriticPolicy`` with :class:`GoalFrameFeatures` and a goal-frame Gaussian (rotation-equivariant).

    Accepts the usual ``ActorCriticPolicy`` arguments (``net_arch``, ``activation_fn``, ``log_std_init``,
    ...); ``features_extractor_class`` is fixed and the action space must be the 2-D velocity Box. gSDE and a
    non-shared features extractor are not supported. ``mirror=True`` reflects the frame so that the nearest
    sensed obstacle lies left of the goal direction (equivariance to reflections as well; a memoryless policy
    then always passes a head-on obstacle on the same side, relative to its neighbours). ``layout`` (a
    :class:`~rantzer_envs.envs.nav.layout.NavObservationLayout` or a mapping of its fields) overrides the layout
    read off the observation space; a lidar layout is refused. ``squash=True`` uses :class:`RadialTanhGaussian`:
    actions inside the unit disk, never clipped by the env, so the policy is rotation-equivariant at every speed
    (with the default unbounded Gaussian, the env's per-component clipping of a large action is not). ``goal_range``
    caps the goal distance seen by the features (:class:`GoalFrameFeatures`). ``log_std_min`` puts a floor under
    the exploration noise: the distribution uses ``max(log_std, log_std_min)`` (PPO's learned ``log_std`` otherwise
    tends to shrink until exploration stops); the deterministic action (the mode) does not depend on it.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *args: Any,
        mirror: bool = False,
        layout: NavObservationLayout | dict[str, Any] | None = None,
        squash: bool = False,
        goal_range: float | None = None,
        log_std_min: float | None = None,
        **kwargs: Any,
    ):
        if not isinstance(action_space, spaces.Box) or action_space.shape != (2,):
            raise ValueError(f"action_space={action_space!r}: GoalFramePolicy needs a Box of shape (2,)")
        table = table_layout(observation_space, layout)
        for key in ("features_extractor_class", "use_sde"):
            if kwargs.get(key) not in (None, False):
                raise ValueError(f"GoalFramePolicy: {key}={kwargs[key]!r} is not supported")
        if kwargs.get("share_features_extractor", True) is not True:
            raise ValueError("GoalFramePolicy: share_features_extractor=False is not supported")
        if not isinstance(mirror, bool):
            raise ValueError(f"mirror={mirror!r}: must be True or False")
        if not isinstance(squash, bool):
            raise ValueError(f"squash={squash!r}: must be True or False")
        if log_std_min is not None and not (isinstance(log_std_min, (int, float)) and math.isfinite(log_std_min)):
            raise ValueError(f"log_std_min={log_std_min!r}: must be a finite number or None")
        kwargs["features_extractor_class"] = GoalFrameFeatures
        kwargs["features_extractor_kwargs"] = {"mirror": mirror, "layout": table, "goal_range": goal_range}
        self.mirror = mirror
        self.layout = table
        self.squash = squash
        self.goal_range = _goal_range(goal_range)
        self.log_std_min = None if log_std_min is None else float(log_std_min)
        super().__init__(observation_space, action_space, *args, **kwargs)
        self.action_dist = RadialTanhGaussian(2) if squash else GoalFrameGaussian(2)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("features_extractor_class", None)
        data.pop("features_extractor_kwargs", None)
        data["mirror"] = self.mirror
        data["squash"] = self.squash
        data["goal_range"] = self.goal_range
        data["log_std_min"] = self.log_std_min
        data["layout"] = {"mode": "table", "max_obstacles": self.layout.max_obstacles, "walls": self.layout.walls}
        return data

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> GoalFrameGaussian:
        log_std = self.log_std if self.log_std_min is None else th.clamp(self.log_std, min=self.log_std_min)
        dist = self.action_dist
        assert isinstance(dist, GoalFrameGaussian)
        return dist.proba_distribution(self.action_net(latent_pi), log_std)

    def _distribution(self, obs: th.Tensor, latent_pi: th.Tensor) -> GoalFrameGaussian:
        flat = obs.reshape(obs.shape[0], -1).float()
        _, u = goal_frame(flat)
        dist = self._get_action_dist_from_latent(latent_pi)
        assert isinstance(dist, GoalFrameGaussian)
        features = self.features_extractor
        assert isinstance(features, GoalFrameFeatures)
        return dist.with_axis(u, features.frame_sign(flat, u) if self.mirror else None)
