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
checkpoint acts on ``gymnasium.make("RantzerNav-v0")`` observations as they are. Only ``observation_mode=
"table"`` is supported, with any ``max_obstacles``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

#: Features per obstacle row: valid, along, lateral, radius, surface distance, along / |o|, lateral / |o|.
ROW_FEATURES = 7
#: Features of the goal: min(d, 1), min(d, 5) / 5, log(d + 0.01).
GOAL_FEATURES = 3
_EPS = 1e-6


def _table_size(observation_space: spaces.Space) -> int:
    """``K`` of a RantzerNav-v0 table observation space ``(2 + 4 K,)``; anything else is a ``ValueError``.

    The ``valid`` column of every row must be bounded by ``[0, 1]``: a RantzerNav-v1 table (``2 + 4 K + 12``
    floats, wall rows of 3 after the obstacle rows) may have a length ``2 + 4 K'`` too, and is refused
    rather than decoded as ``K'`` obstacle rows.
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
            f"observation_space of shape {tuple(shape)}: GoalFramePolicy decodes the RantzerNav-v0 table "
            "(rows dx, dy, radius, valid); these bounds are not of that table (RantzerNav-v1 adds wall rows: "
            "use MlpPolicy there)"
        )
    return (shape[0] - 2) // 4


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


def to_world(u: th.Tensor, a: th.Tensor, sign: th.Tensor | None = None) -> th.Tensor:
    """Goal-frame vectors ``a`` ``(B, 2)`` in the world frame: ``a_0 u + sign a_1 u_perp``."""
    a1 = a[:, 1] if sign is None else sign * a[:, 1]
    return th.stack((a[:, 0] * u[:, 0] - a1 * u[:, 1], a[:, 0] * u[:, 1] + a1 * u[:, 0]), dim=1)


def to_goal(u: th.Tensor, a: th.Tensor, sign: th.Tensor | None = None) -> th.Tensor:
    """World vectors ``a`` ``(B, 2)`` in the goal frame (the inverse of :func:`to_world`)."""
    a1 = -a[:, 0] * u[:, 1] + a[:, 1] * u[:, 0]
    return th.stack((a[:, 0] * u[:, 0] + a[:, 1] * u[:, 1], a1 if sign is None else sign * a1), dim=1)


class GoalFrameFeatures(BaseFeaturesExtractor):
    """Rotation-invariant features of a RantzerNav table observation, ``3 + 7 K`` of them.

    Goal: ``min(d, 1)``, ``min(d, 5) / 5``, ``log(d + 0.01)``. Per row (zero for unused rows): ``valid``,
    the goal-frame offset ``(a, b)`` of the obstacle centre, the inflated radius ``R``, the surface distance
    ``|o| - R`` and the direction ``(a, b) / |o|``.

    With ``mirror=True`` the frame is also reflected so that the nearest sensed obstacle lies on the left
    (``b >= 0``): the features are then invariant to reflections about the goal direction too.
    """

    def __init__(self, observation_space: spaces.Space, mirror: bool = False) -> None:
        k = _table_size(observation_space)
        super().__init__(observation_space, GOAL_FEATURES + ROW_FEATURES * k)
        self.max_obstacles = k
        self.mirror = bool(mirror)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        obs = observations.reshape(observations.shape[0], -1)
        d, u = goal_frame(obs)
        rows = obs[:, 2:].reshape(obs.shape[0], self.max_obstacles, 4)
        ox, oy, radius, valid = rows.unbind(dim=2)
        ux, uy = u[:, 0:1], u[:, 1:2]
        along = ox * ux + oy * uy
        lateral = -ox * uy + oy * ux
        if self.mirror:
            lateral = lateral * lateral_sign(obs, u)[:, None]
        dist = th.sqrt(ox * ox + oy * oy + _EPS * _EPS)
        row = th.stack((valid, along, lateral, radius, dist - radius, along / dist, lateral / dist), dim=2)
        row = row * valid[:, :, None]
        goal = th.stack((th.clamp(d, max=1.0), th.clamp(d, max=5.0) / 5.0, th.log(d + 0.01)), dim=1)
        return th.cat((goal, row.reshape(obs.shape[0], -1)), dim=1)


class GoalFrameGaussian(DiagGaussianDistribution):
    """A diagonal Gaussian in the goal frame, seen in the world frame (samples and mode rotated by ``u``)."""

    def __init__(self, action_dim: int) -> None:
        super().__init__(action_dim)
        self.axis: th.Tensor | None = None
        self.sign: th.Tensor | None = None

    def with_axis(self, axis: th.Tensor, sign: th.Tensor | None = None) -> GoalFrameGaussian:
        """Set the goal axis ``u`` ``(B, 2)`` and, for a mirrored frame, the lateral sign ``(B,)``."""
        self.axis = axis
        self.sign = sign
        return self

    def _u(self) -> th.Tensor:
        if self.axis is None:
            raise RuntimeError("GoalFrameGaussian: with_axis() was not called")
        return self.axis

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        return super().log_prob(to_goal(self._u(), actions, self.sign))

    def sample(self) -> th.Tensor:
        return to_world(self._u(), super().sample(), self.sign)

    def mode(self) -> th.Tensor:
        return to_world(self._u(), super().mode(), self.sign)

    def actions_from_params(
        self,
        mean_actions: th.Tensor,
        log_std: th.Tensor,
        deterministic: bool = False,
        *,
        axis: th.Tensor | None = None,
        sign: th.Tensor | None = None,
    ) -> th.Tensor:
        """World actions from goal-frame parameters; ``axis`` (the goal axis ``u``) is required."""
        if axis is None:
            raise ValueError("axis: GoalFrameGaussian needs the goal axis u (B, 2) to produce world actions")
        self.proba_distribution(mean_actions, log_std)
        return self.with_axis(axis, sign).get_actions(deterministic=deterministic)

    def log_prob_from_params(
        self,
        mean_actions: th.Tensor,
        log_std: th.Tensor,
        *,
        axis: th.Tensor | None = None,
        sign: th.Tensor | None = None,
    ) -> tuple[th.Tensor, th.Tensor]:
        """World actions and their log-probabilities from goal-frame parameters (``axis`` required)."""
        actions = self.actions_from_params(mean_actions, log_std, axis=axis, sign=sign)
        return actions, self.log_prob(actions)


class GoalFramePolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` with :class:`GoalFrameFeatures` and a goal-frame Gaussian (rotation-equivariant).

    Accepts the usual ``ActorCriticPolicy`` arguments (``net_arch``, ``activation_fn``, ``log_std_init``,
    ...); ``features_extractor_class`` is fixed and the action space must be the 2-D velocity Box. gSDE and a
    non-shared features extractor are not supported. ``mirror=True`` reflects the frame so that the nearest
    sensed obstacle lies left of the goal direction (equivariance to reflections as well; a memoryless policy
    then always passes a head-on obstacle on the same side, relative to its neighbours).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *args: Any,
        mirror: bool = False,
        **kwargs: Any,
    ):
        if not isinstance(action_space, spaces.Box) or action_space.shape != (2,):
            raise ValueError(f"action_space={action_space!r}: GoalFramePolicy needs a Box of shape (2,)")
        _table_size(observation_space)
        for key in ("features_extractor_class", "use_sde"):
            if kwargs.get(key) not in (None, False):
                raise ValueError(f"GoalFramePolicy: {key}={kwargs[key]!r} is not supported")
        if kwargs.get("share_features_extractor", True) is not True:
            raise ValueError("GoalFramePolicy: share_features_extractor=False is not supported")
        if not isinstance(mirror, bool):
            raise ValueError(f"mirror={mirror!r}: must be True or False")
        kwargs["features_extractor_class"] = GoalFrameFeatures
        kwargs["features_extractor_kwargs"] = {"mirror": mirror}
        self.mirror = mirror
        super().__init__(observation_space, action_space, *args, **kwargs)
        self.action_dist = GoalFrameGaussian(2)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("features_extractor_class", None)
        data.pop("features_extractor_kwargs", None)
        data["mirror"] = self.mirror
        return data

    def _distribution(self, obs: th.Tensor, latent_pi: th.Tensor) -> GoalFrameGaussian:
        flat = obs.reshape(obs.shape[0], -1).float()
        _, u = goal_frame(flat)
        dist = self._get_action_dist_from_latent(latent_pi)
        assert isinstance(dist, GoalFrameGaussian)
        return dist.with_axis(u, lateral_sign(flat, u) if self.mirror else None)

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
