"""A reflection-equivariant actor-critic for a RantzerNav robot that cannot move sideways (``policy:
RobotFramePolicy``).

A unicycle (``kinematics="unicycle"``) observes the goal, the obstacles and the walls in its own frame (``x``
ahead, ``y`` to its left) and acts with ``(v, omega)``: the rotation symmetry that
:class:`~rantzer_envs.sb3.goal_frame.GoalFramePolicy` builds in is already in the observation, and what is left
is the reflection about the heading, ``y -> -y`` with ``omega -> -omega`` (``v`` unchanged).
:class:`RobotFramePolicy` builds that in:

* :class:`RobotFrameFeatures`: the goal distance (``min(d, 1)``, ``min(d, 5) / 5``, ``log(min(d, goal_range) +
  0.01)``) and bearing ``(x, y) / d``; per sensed obstacle ``valid``, its offset ``(x, y)``, inflated radius ``R``,
  surface distance ``|o| - R`` and direction ``(x, y) / |o|``; per sensed wall ``valid``, the offset of its nearest
  point, its distance and direction; with ``mirror=True`` every ``y`` is multiplied by the frame's sign ``s``:
  ``-1`` when the nearest sensed thing (obstacle row 0 or a wall, :func:`~rantzer_envs.sb3.goal_frame.wall_sign`)
  lies to the right of the heading, else ``+1``.
* The Gaussian lives in that mirrored frame: the env's action is ``(v, s omega)``
  (:class:`~rantzer_envs.sb3.frame_dist.GoalFrameGaussian` on the fixed axis ``(1, 0)``); a reflection has unit
  Jacobian, so log-probabilities and entropies are exact.

The action must be ``(v, omega)`` (``kinematics="unicycle"``); the wheel speeds of ``"diff_drive"`` reflect into
each other and are not supported. The policy reads raw observations (the features are on unit scales).
"""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from rantzer_envs.envs.nav.layout import GOAL_SIZE, ROW, WALL_NAMES, WALL_ROW, NavObservationLayout
from rantzer_envs.sb3.frame_dist import GoalFrameGaussian
from rantzer_envs.sb3.goal_frame import FramedActorCriticPolicy, _goal_range, wall_sign

__all__ = ["RobotFrameFeatures", "RobotFramePolicy", "robot_frame_layout"]

#: Features of the goal: min(d, 1), min(d, 5) / 5, log(min(d, goal_range) + 0.01), x / d, y / d.
GOAL_FEATURES = 5
#: Features per obstacle row: valid, x, y, radius, surface distance, x / |o|, y / |o|.
ROW_FEATURES = 7
#: Features per wall row: valid, x, y, distance, x / distance, y / distance.
WALL_FEATURES = 6
_WALLS = len(WALL_NAMES)
_EPS = 1e-6


def robot_frame_layout(observation_space: spaces.Space) -> NavObservationLayout:
    """The version 1 table layout (``2 + 4 K + 12`` floats, wall rows last) of a unicycle's observation space."""
    shape = getattr(observation_space, "shape", None)
    extra = WALL_ROW * _WALLS
    if (
        not isinstance(observation_space, spaces.Box)
        or shape is None
        or len(shape) != 1
        or shape[0] < GOAL_SIZE + ROW + extra
        or (shape[0] - GOAL_SIZE - extra) % ROW
    ):
        raise ValueError(
            f"observation_space={observation_space!r}: RobotFramePolicy needs a RantzerNav-v1 table observation, "
            "a Box of shape (2 + 4 K + 12,) (version=1, observation_mode='table')"
        )
    return NavObservationLayout("table", max_obstacles=(shape[0] - GOAL_SIZE - extra) // ROW, walls=True)


def frame_sign(obs: th.Tensor, k: int) -> th.Tensor:
    """The reflection ``s`` ``(B,)`` of the mirrored robot frame: ``-1`` where the nearest sensed thing lies
    right of the heading (``y < 0``), else ``+1``."""
    heading = th.zeros(obs.shape[0], 2, dtype=obs.dtype, device=obs.device)
    heading[:, 0] = 1.0
    return wall_sign(obs, heading, k)


class RobotFrameFeatures(BaseFeaturesExtractor):
    """Features of a unicycle's table observation (already in its frame), ``5 + 7 K + 6 x 4`` of them; with
    ``mirror=True`` reflected so that the nearest sensed thing lies on the left (module docstring)."""

    def __init__(self, observation_space: spaces.Space, mirror: bool = True, goal_range: float | None = None) -> None:
        layout = robot_frame_layout(observation_space)
        k = layout.max_obstacles
        super().__init__(observation_space, GOAL_FEATURES + ROW_FEATURES * k + WALL_FEATURES * _WALLS)
        self.max_obstacles = k
        self.mirror = bool(mirror)
        self.goal_range = _goal_range(goal_range)

    def sign(self, obs: th.Tensor) -> th.Tensor | None:
        """The frame's reflection ``(B,)`` (None without ``mirror``)."""
        return frame_sign(obs, self.max_obstacles) if self.mirror else None

    def forward(self, observations: th.Tensor) -> th.Tensor:
        obs = observations.reshape(observations.shape[0], -1)
        n, k = obs.shape[0], self.max_obstacles
        sign = self.sign(obs)
        s = th.ones(n, 1, dtype=obs.dtype) if sign is None else sign[:, None]
        gx, gy = obs[:, 0:1], obs[:, 1:2] * s
        d = th.sqrt(gx * gx + gy * gy + _EPS * _EPS)
        far = d if self.goal_range is None else th.clamp(d, max=self.goal_range)
        goal = th.cat((th.clamp(d, max=1.0), th.clamp(d, max=5.0) / 5.0, th.log(far + 0.01), gx / d, gy / d), dim=1)
        end = GOAL_SIZE + ROW * k
        ox, oy, radius, valid = obs[:, GOAL_SIZE:end].reshape(n, k, ROW).unbind(dim=2)
        oy = oy * s
        dist = th.sqrt(ox * ox + oy * oy + _EPS * _EPS)
        row = th.stack((valid, ox, oy, radius, dist - radius, ox / dist, oy / dist), dim=2) * valid[:, :, None]
        wx, wy, wvalid = obs[:, end : end + WALL_ROW * _WALLS].reshape(n, _WALLS, WALL_ROW).unbind(dim=2)
        wy = wy * s
        w_dist = th.sqrt(wx * wx + wy * wy + _EPS * _EPS)
        wall = th.stack((wvalid, wx, wy, w_dist, wx / w_dist, wy / w_dist), dim=2) * wvalid[:, :, None]
        return th.cat((goal, row.reshape(n, -1), wall.reshape(n, -1)), dim=1)


class RobotFramePolicy(FramedActorCriticPolicy):
    """``ActorCriticPolicy`` with :class:`RobotFrameFeatures` and a Gaussian in the mirrored robot frame (the env's
    action is ``(v, s omega)``), for ``kinematics="unicycle"``.

    Accepts the usual ``ActorCriticPolicy`` arguments; ``mirror`` (default True) and ``goal_range`` as in
    :class:`RobotFrameFeatures`. gSDE and a non-shared features extractor are not supported.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *args: Any,
        mirror: bool = True,
        goal_range: float | None = None,
        **kwargs: Any,
    ) -> None:
        if not isinstance(action_space, spaces.Box) or action_space.shape != (2,):
            raise ValueError(f"action_space={action_space!r}: RobotFramePolicy needs the (v, omega) Box of shape (2,)")
        robot_frame_layout(observation_space)
        for key in ("features_extractor_class", "use_sde"):
            if kwargs.get(key) not in (None, False):
                raise ValueError(f"RobotFramePolicy: {key}={kwargs[key]!r} is not supported")
        if kwargs.get("share_features_extractor", True) is not True:
            raise ValueError("RobotFramePolicy: share_features_extractor=False is not supported")
        if not isinstance(mirror, bool):
            raise ValueError(f"mirror={mirror!r}: must be True or False")
        kwargs["features_extractor_class"] = RobotFrameFeatures
        kwargs["features_extractor_kwargs"] = {"mirror": mirror, "goal_range": goal_range}
        self.mirror = mirror
        self.goal_range = _goal_range(goal_range)
        super().__init__(observation_space, action_space, *args, **kwargs)
        self.action_dist = GoalFrameGaussian(2)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("features_extractor_class", None)
        data.pop("features_extractor_kwargs", None)
        data["mirror"] = self.mirror
        data["goal_range"] = self.goal_range
        return data

    def _distribution(self, obs: th.Tensor, latent_pi: th.Tensor) -> GoalFrameGaussian:
        flat = obs.reshape(obs.shape[0], -1).float()
        dist = self.action_dist
        assert isinstance(dist, GoalFrameGaussian)
        dist.proba_distribution(self.action_net(latent_pi), self.log_std)
        features = self.features_extractor
        assert isinstance(features, RobotFrameFeatures)
        axis = th.zeros(flat.shape[0], 2, dtype=flat.dtype)
        axis[:, 0] = 1.0
        return dist.with_axis(axis, features.sign(flat))
