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

import math
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from rantzer_envs.envs.nav.layout import GOAL_SIZE, ROW, WALL_NAMES, WALL_ROW, NavObservationLayout
from rantzer_envs.sb3.frame_dist import GoalFrameGaussian, RadialTanhGaussian
from rantzer_envs.sb3.goal_frame import GOAL_FEATURES as GOAL_FRAME_GOAL_FEATURES
from rantzer_envs.sb3.goal_frame import ROW_FEATURES as GOAL_FRAME_ROW_FEATURES
from rantzer_envs.sb3.goal_frame import (
    FramedActorCriticPolicy,
    GoalFrameFeatures,
    _goal_range,
    goal_frame,
    table_layout,
    wall_sign,
)

__all__ = [
    "OFFSET_DEFAULTS",
    "OFFSET_OPTIONS",
    "OffsetFrameFeatures",
    "OffsetFramePolicy",
    "OffsetPointGaussian",
    "RobotFrameFeatures",
    "RobotFramePolicy",
    "offset_frame_distribution",
    "offset_frame_parameters",
    "offset_frame_setup",
    "robot_frame_layout",
]

#: Features of the goal: min(d, 1), min(d, 5) / 5, log(min(d, goal_range) + 0.01), x / d, y / d.
GOAL_FEATURES = 5
#: Features per obstacle row: valid, x, y, radius, surface distance, x / |o|, y / |o|.
ROW_FEATURES = 7
#: Features per wall row: valid, x, y, distance, x / distance, y / distance.
WALL_FEATURES = 6
_WALLS = len(WALL_NAMES)
_EPS = 1e-6
#: The sides :class:`OffsetFrameFeatures` can mirror by.
MIRROR_BY = ("nearest", "goal")


def robot_frame_layout(observation_space: spaces.Space, policy: str = "RobotFramePolicy") -> NavObservationLayout:
    """The version 1 table layout (``2 + 4 K + 12`` floats, wall rows last) of a unicycle's observation space,
    recognised by its shape and its bounds (a version 0 table of the same length is refused)."""
    shape = getattr(observation_space, "shape", None)
    extra = WALL_ROW * _WALLS
    ok = (
        isinstance(observation_space, spaces.Box)
        and shape is not None
        and len(shape) == 1
        and shape[0] >= GOAL_SIZE + ROW + extra
        and (shape[0] - GOAL_SIZE - extra) % ROW == 0
    )
    if ok:
        assert isinstance(observation_space, spaces.Box)
        try:
            ok = table_layout(observation_space).walls
        except ValueError:
            ok = False
    if not ok:
        raise ValueError(
            f"observation_space={observation_space!r}: {policy} needs a RantzerNav-v1 table observation, "
            "a Box of shape (2 + 4 K + 12,) (version=1, observation_mode='table')"
        )
    assert shape is not None
    return NavObservationLayout("table", max_obstacles=(shape[0] - GOAL_SIZE - extra) // ROW, walls=True)


def check_unicycle_policy(
    policy: str, observation_space: spaces.Space, action_space: spaces.Space, kwargs: dict[str, Any], mirror: object
) -> None:
    """The arguments a robot-frame policy ``policy`` refuses (``ValueError`` naming the field): an action space
    other than the ``(v, omega)`` Box, an observation other than the v1 table, a features extractor of its own,
    gSDE, a non-shared extractor, a ``mirror`` that is not a bool."""
    if not isinstance(action_space, spaces.Box) or action_space.shape != (2,):
        raise ValueError(f"action_space={action_space!r}: {policy} needs the (v, omega) Box of shape (2,)")
    robot_frame_layout(observation_space, policy)
    for key in ("features_extractor_class", "use_sde"):
        if kwargs.get(key) not in (None, False):
            raise ValueError(f"{policy}: {key}={kwargs[key]!r} is not supported")
    if kwargs.get("share_features_extractor", True) is not True:
        raise ValueError(f"{policy}: share_features_extractor=False is not supported")
    if not isinstance(mirror, bool):
        raise ValueError(f"mirror={mirror!r}: must be True or False")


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
        check_unicycle_policy("RobotFramePolicy", observation_space, action_space, kwargs, mirror)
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


class OffsetPointGaussian(RadialTanhGaussian):
    """:class:`~rantzer_envs.sb3.frame_dist.RadialTanhGaussian` (a velocity ``u`` in the unit disk, sampled in the
    goal frame and rotated into the robot's frame) followed by the offset-point map ``(v, omega) = (u_x, k u_y)``.

    With ``k = v_max / (l omega_max)`` this is the feedback linearisation of docs/theory.md,
    "Robots that cannot move sideways": the point ``l`` ahead of the robot moves with velocity ``u v_max`` (while
    ``|k u_y| <= 1``; beyond, the env clips the turn rate). The map is linear with determinant ``k``, so
    log-probabilities stay exact (``log p(a) = log p_u(u) - log k``).
    """

    def __init__(self, action_dim: int, turn_gain: float) -> None:
        super().__init__(action_dim)
        self.turn_gain = float(turn_gain)

    def _action(self, u: th.Tensor) -> th.Tensor:
        return th.stack((u[:, 0], self.turn_gain * u[:, 1]), dim=1)

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        u = th.stack((actions[:, 0], actions[:, 1] / self.turn_gain), dim=1)
        return super().log_prob(u) - math.log(self.turn_gain)

    def sample(self) -> th.Tensor:
        return self._action(super().sample())

    def mode(self) -> th.Tensor:
        return self._action(super().mode())


class OffsetFrameFeatures(GoalFrameFeatures):
    """:class:`~rantzer_envs.sb3.goal_frame.GoalFrameFeatures` of a unicycle's table observation (the goal-frame,
    optionally mirrored, features of the goal, the obstacle rows and the wall rows), followed by the robot's heading
    in that frame, ``(cos, sin)`` of its angle from the goal direction (reflected with the frame); with
    ``heading=False`` not (the features are then the holonomic policy's: the velocity they give does not depend on
    the heading, and the offset-point map alone turns the robot; ``mirror_by`` must then be ``"nearest"``).

    ``row_set=W > 0`` replaces the ``7 K`` features of the obstacle rows by ``W`` features of the set of sensed
    obstacles: a shared encoder (two ``tanh`` layers of width ``W``) of each valid row, max-pooled over the rows
    (zero when none is sensed). The rows are sorted by distance, so where two obstacles are about equally near, a
    small motion swaps rows 0 and 1 and the flat features jump; the pooled ones do not depend on the rows' order.

    ``mirror_by`` says which side the mirrored frame fixes: ``"nearest"`` (GoalFrameFeatures' rule: the nearest
    sensed thing lies left of the goal direction; no reflection when nothing is sensed) or ``"goal"`` (the goal
    lies left of the heading, so the heading's angle from the goal direction is never positive). A robot's
    translation moves the first side, its turns never do; the second moves only as the robot turns."""

    def __init__(
        self,
        observation_space: spaces.Space,
        mirror: bool = True,
        goal_range: float | None = None,
        mirror_by: str = "nearest",
        heading: bool = True,
        row_set: int = 0,
    ) -> None:
        robot_frame_layout(observation_space, "OffsetFramePolicy")
        if mirror_by not in MIRROR_BY:
            raise ValueError(f"mirror_by={mirror_by!r}: must be one of {MIRROR_BY}")
        if not isinstance(heading, bool):
            raise ValueError(f"heading={heading!r}: must be True or False")
        if not heading and mirror and mirror_by == "goal":
            raise ValueError(
                "heading=False with mirror_by='goal': the goal's side of the heading is the heading; "
                "use mirror_by='nearest' or mirror=False"
            )
        if isinstance(row_set, bool) or not isinstance(row_set, int) or row_set < 0:
            raise ValueError(f"row_set={row_set!r}: must be an int >= 0 (0: the flat rows)")
        super().__init__(observation_space, mirror=mirror, goal_range=goal_range)
        self.mirror_by = mirror_by
        self.heading = heading
        if heading:
            self._features_dim += 2
        self.row_set = row_set
        self.row_encoder: nn.Module | None = None
        if row_set:
            self.row_encoder = nn.Sequential(
                nn.Linear(GOAL_FRAME_ROW_FEATURES, row_set), nn.Tanh(), nn.Linear(row_set, row_set), nn.Tanh()
            )
            self._features_dim += row_set - GOAL_FRAME_ROW_FEATURES * self.max_obstacles

    def _pooled(self, features: th.Tensor) -> th.Tensor:
        """GoalFrameFeatures' ``features`` with the obstacle rows replaced by their max-pooled encoding."""
        assert self.row_encoder is not None
        n, k = features.shape[0], self.max_obstacles
        start, stop = GOAL_FRAME_GOAL_FEATURES, GOAL_FRAME_GOAL_FEATURES + GOAL_FRAME_ROW_FEATURES * k
        rows = features[:, start:stop].reshape(n, k, GOAL_FRAME_ROW_FEATURES)
        valid = rows[:, :, 0:1] > 0.5
        encoded = th.where(valid, self.row_encoder(rows), th.tensor(-math.inf, dtype=features.dtype))
        pooled = th.where(valid.any(dim=1), encoded.max(dim=1).values, th.zeros((), dtype=features.dtype))
        return th.cat((features[:, :start], pooled, features[:, stop:]), dim=1)

    def frame_sign(self, obs: th.Tensor, u: th.Tensor) -> th.Tensor:
        """The reflection of the mirrored frame ``(B,)`` (``+1``: none), by ``mirror_by``."""
        if self.mirror_by == "goal":
            return th.where(u[:, 1] < 0, -1.0, 1.0).to(obs.dtype)
        return super().frame_sign(obs, u)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        obs = observations.reshape(observations.shape[0], -1)
        features = super().forward(obs)
        if self.row_encoder is not None:
            features = self._pooled(features)
        if not self.heading:
            return features
        _, u = goal_frame(obs)
        heading_lateral = -u[:, 1]
        if self.mirror:
            heading_lateral = heading_lateral * self.frame_sign(obs, u)
        return th.cat((features, u[:, 0:1], heading_lateral[:, None]), dim=1)


#: The options of :class:`OffsetFramePolicy` and its recurrent twin, with their defaults (saved beside SB3's).
OFFSET_DEFAULTS: dict[str, Any] = {
    "mirror": True,
    "goal_range": None,
    "turn_gain": 3.0,
    "mirror_by": "nearest",
    "heading": True,
    "row_set": 0,
}
OFFSET_OPTIONS = tuple(OFFSET_DEFAULTS)


def offset_frame_setup(
    policy: Any, observation_space: spaces.Space, action_space: spaces.Space, kwargs: dict[str, Any]
) -> float:
    """Takes the options of an offset-frame policy (:data:`OFFSET_DEFAULTS`) out of SB3's ``kwargs``, checks them
    (``ValueError`` naming the field), keeps them as attributes of ``policy`` and puts :class:`OffsetFrameFeatures`
    with them into ``kwargs``; returns ``turn_gain``."""
    opts = {key: kwargs.pop(key, default) for key, default in OFFSET_DEFAULTS.items()}
    name = type(policy).__name__
    check_unicycle_policy(name, observation_space, action_space, kwargs, opts["mirror"])
    turn_gain = opts["turn_gain"]
    if isinstance(turn_gain, bool) or not isinstance(turn_gain, (int, float)) or not 0 < turn_gain < math.inf:
        raise ValueError(f"turn_gain={turn_gain!r}: must be a finite number > 0 (omega per unit of lateral u)")
    kwargs["features_extractor_class"] = OffsetFrameFeatures
    kwargs["features_extractor_kwargs"] = {
        k: opts[k] for k in ("mirror", "goal_range", "mirror_by", "heading", "row_set")
    }
    for key in ("mirror", "mirror_by", "heading", "row_set"):
        setattr(policy, key, opts[key])
    policy.goal_range = _goal_range(opts["goal_range"])
    policy.turn_gain = float(turn_gain)
    return policy.turn_gain


def offset_frame_parameters(policy: Any, data: dict[str, Any]) -> dict[str, Any]:
    """SB3's saved constructor parameters ``data`` of an offset-frame policy, with its options in place of the
    features extractor (which the policy builds itself)."""
    data.pop("features_extractor_class", None)
    data.pop("features_extractor_kwargs", None)
    for key in OFFSET_OPTIONS:
        data[key] = getattr(policy, key)
    return data


def offset_frame_distribution(policy: Any, obs: th.Tensor, latent_pi: th.Tensor) -> GoalFrameGaussian:
    """The action distribution of an offset-frame policy from the latent ``latent_pi`` of the observations
    ``obs``: its :class:`OffsetPointGaussian`, turned back from their (mirrored) goal frame."""
    flat = obs.reshape(obs.shape[0], -1).float()
    _, u = goal_frame(flat)
    dist = policy.action_dist
    assert isinstance(dist, OffsetPointGaussian)
    dist.proba_distribution(policy.action_net(latent_pi), policy.log_std)
    features = policy.features_extractor
    assert isinstance(features, OffsetFrameFeatures)
    return dist.with_axis(u, features.frame_sign(flat, u) if policy.mirror else None)


class OffsetFramePolicy(FramedActorCriticPolicy):
    """A goal-frame velocity policy for a unicycle, tracked at an offset point (``policy: OffsetFramePolicy``).

    The network is :class:`~rantzer_envs.sb3.goal_frame.GoalFramePolicy`'s (rotation-equivariant, optionally
    mirrored, radially squashed Gaussian), fed :class:`OffsetFrameFeatures` (its features plus the robot's
    heading in the goal frame). Its velocity ``u`` (in the robot's frame, inside the unit disk) becomes the env's
    action ``(v, omega) = (u_x, turn_gain u_y)`` (:class:`OffsetPointGaussian`): the offset-point feedback
    linearisation with ``l = v_max / (turn_gain omega_max)``, so the network learns what a holonomic robot would,
    and the map, not the network, turns the robot. It is still PPO from scratch: no analytic controller and no
    imitation are in it. The action must be ``(v, omega)`` (``kinematics="unicycle"``).

    Accepts the usual ``ActorCriticPolicy`` arguments; ``mirror`` (default True), ``goal_range`` as in
    :class:`~rantzer_envs.sb3.goal_frame.GoalFrameFeatures`, ``mirror_by``, ``heading`` (default True) and
    ``row_set`` (default 0) as in :class:`OffsetFrameFeatures`, ``turn_gain`` (default 3, ``> 0``). gSDE and a
    non-shared features extractor are not supported.
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space, *args: Any, **kwargs: Any) -> None:
        turn_gain = offset_frame_setup(self, observation_space, action_space, kwargs)  # the options of the docstring
        super().__init__(observation_space, action_space, *args, **kwargs)
        self.action_dist = OffsetPointGaussian(2, turn_gain)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return offset_frame_parameters(self, super()._get_constructor_parameters())

    def _distribution(self, obs: th.Tensor, latent_pi: th.Tensor) -> GoalFrameGaussian:
        return offset_frame_distribution(self, obs, latent_pi)
