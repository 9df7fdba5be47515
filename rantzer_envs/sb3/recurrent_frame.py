"""A recurrent twin of :class:`~rantzer_envs.sb3.robot_frame.OffsetFramePolicy`, for sb3-contrib's
``RecurrentPPO`` (``--algo ppo_lstm``, ``policy: RecurrentOffsetFramePolicy``).

A memoryless deterministic policy can only answer an observation by one action. Where the same few observations
follow each other (a unicycle in front of a cluster it does not dare to pass, turning left, then right), it turns
back and forth for ever. An LSTM between the features and the heads lets the policy remember what it did.

Needs sb3-contrib (``pip install rantzer-envs[train]``).
"""

from __future__ import annotations

import math
from typing import Any

import torch as th
from gymnasium import spaces
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.distributions import Distribution

from rantzer_envs.sb3.goal_frame import GoalFrameGaussian, _goal_range, goal_frame
from rantzer_envs.sb3.robot_frame import OffsetFrameFeatures, OffsetPointGaussian, check_unicycle_policy

__all__ = ["RecurrentOffsetFramePolicy"]


class RecurrentOffsetFramePolicy(RecurrentActorCriticPolicy):
    """:class:`~rantzer_envs.sb3.robot_frame.OffsetFramePolicy` with sb3-contrib's LSTM between the features and
    the heads: :class:`~rantzer_envs.sb3.robot_frame.OffsetFrameFeatures` (goal-frame, optionally mirrored
    features plus the heading), an LSTM (``lstm_hidden_size``, ``n_lstm_layers``; for the critic too unless
    ``enable_critic_lstm=False``), the MLP heads, and the offset-point map of a velocity ``u`` in the unit disk
    (:class:`~rantzer_envs.sb3.robot_frame.OffsetPointGaussian`, ``(v, omega) = (u_x, turn_gain u_y)``), turned
    back from the goal frame of the current observation. Options as for ``OffsetFramePolicy``, plus
    ``RecurrentActorCriticPolicy``'s. gSDE and a non-shared features extractor are not supported.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *args: Any,
        mirror: bool = True,
        goal_range: float | None = None,
        turn_gain: float = 3.0,
        mirror_by: str = "nearest",
        heading: bool = True,
        row_set: int = 0,
        **kwargs: Any,
    ) -> None:
        check_unicycle_policy("RecurrentOffsetFramePolicy", observation_space, action_space, kwargs, mirror)
        if kwargs.get("shared_lstm"):
            raise ValueError("RecurrentOffsetFramePolicy: shared_lstm=True is not supported")
        if isinstance(turn_gain, bool) or not isinstance(turn_gain, (int, float)) or not 0 < turn_gain < math.inf:
            raise ValueError(f"turn_gain={turn_gain!r}: must be a finite number > 0 (omega per unit of lateral u)")
        kwargs["features_extractor_class"] = OffsetFrameFeatures
        kwargs["features_extractor_kwargs"] = {
            "mirror": mirror,
            "goal_range": goal_range,
            "mirror_by": mirror_by,
            "heading": heading,
            "row_set": row_set,
        }
        self.mirror = mirror
        self.mirror_by = mirror_by
        self.heading = heading
        self.row_set = row_set
        self.goal_range = _goal_range(goal_range)
        self.turn_gain = float(turn_gain)
        #: The observations whose action distribution is being built (set by the three methods that build one).
        self._frame_obs: th.Tensor | None = None
        super().__init__(observation_space, action_space, *args, **kwargs)
        self.action_dist = OffsetPointGaussian(2, self.turn_gain)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("features_extractor_class", None)
        data.pop("features_extractor_kwargs", None)
        data["mirror"] = self.mirror
        data["goal_range"] = self.goal_range
        data["turn_gain"] = self.turn_gain
        data["mirror_by"] = self.mirror_by
        data["heading"] = self.heading
        data["row_set"] = self.row_set
        return data

    # The parent builds the distribution from the latent alone; the frame it is turned back with is the
    # observation's, so each method that builds one keeps its observations for ``_get_action_dist_from_latent``.
    def forward(  # type: ignore[override]  # sb3-contrib's signature
        self, obs: th.Tensor, lstm_states: RNNStates, episode_starts: th.Tensor, deterministic: bool = False
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, RNNStates]:
        self._frame_obs = obs
        try:
            return super().forward(obs, lstm_states, episode_starts, deterministic)
        finally:
            self._frame_obs = None

    def get_distribution(  # type: ignore[override]  # sb3-contrib's signature
        self, obs: th.Tensor, lstm_states: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor
    ) -> tuple[Distribution, tuple[th.Tensor, ...]]:
        self._frame_obs = obs
        try:
            return super().get_distribution(obs, lstm_states, episode_starts)
        finally:
            self._frame_obs = None

    def evaluate_actions(  # type: ignore[override]  # sb3-contrib's signature
        self, obs: th.Tensor, actions: th.Tensor, lstm_states: RNNStates, episode_starts: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        self._frame_obs = obs
        try:
            return super().evaluate_actions(obs, actions, lstm_states, episode_starts)
        finally:
            self._frame_obs = None

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> GoalFrameGaussian:
        if self._frame_obs is None:
            raise RuntimeError("RecurrentOffsetFramePolicy: an action distribution needs its observations")
        flat = self._frame_obs.reshape(self._frame_obs.shape[0], -1).float()
        _, u = goal_frame(flat)
        dist = self.action_dist
        assert isinstance(dist, OffsetPointGaussian)
        dist.proba_distribution(self.action_net(latent_pi), self.log_std)
        features = self.features_extractor
        assert isinstance(features, OffsetFrameFeatures)
        return dist.with_axis(u, features.frame_sign(flat, u) if self.mirror else None)
