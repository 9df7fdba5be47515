"""A recurrent twin of :class:`~rantzer_envs.sb3.robot_frame.OffsetFramePolicy`, for sb3-contrib's
``RecurrentPPO`` (``--algo ppo_lstm``, ``policy: RecurrentOffsetFramePolicy``).

A memoryless deterministic policy can only answer an observation by one action. Where the same few observations
follow each other (a unicycle in front of a cluster it does not dare to pass, turning left, then right), it turns
back and forth for ever. An LSTM between the features and the heads lets the policy remember what it did.

Needs sb3-contrib (``pip install rantzer-envs[train]``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch as th
from gymnasium import spaces
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.distributions import Distribution

from rantzer_envs.sb3.goal_frame import GoalFrameGaussian
from rantzer_envs.sb3.robot_frame import (
    OffsetPointGaussian,
    offset_frame_distribution,
    offset_frame_parameters,
    offset_frame_setup,
)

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

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space, *args: Any, **kwargs: Any) -> None:
        if kwargs.get("shared_lstm"):
            raise ValueError("RecurrentOffsetFramePolicy: shared_lstm=True is not supported")
        turn_gain = offset_frame_setup(self, observation_space, action_space, kwargs)  # OffsetFramePolicy's options
        #: The observations whose action distribution is being built (set by the three methods that build one).
        self._frame_obs: th.Tensor | None = None
        super().__init__(observation_space, action_space, *args, **kwargs)
        self.action_dist = OffsetPointGaussian(2, turn_gain)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return offset_frame_parameters(self, super()._get_constructor_parameters())

    @contextmanager
    def _framed(self, obs: th.Tensor) -> Iterator[None]:
        """Keeps ``obs`` for :meth:`_get_action_dist_from_latent` while the parent builds a distribution."""
        self._frame_obs = obs
        try:
            yield
        finally:
            self._frame_obs = None

    # The parent builds the distribution from the latent alone; the frame it is turned back with is the
    # observation's, so each method that builds one keeps its observations for ``_get_action_dist_from_latent``.
    def forward(  # type: ignore[override]  # sb3-contrib's signature
        self, obs: th.Tensor, lstm_states: RNNStates, episode_starts: th.Tensor, deterministic: bool = False
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, RNNStates]:
        with self._framed(obs):
            return super().forward(obs, lstm_states, episode_starts, deterministic)

    def get_distribution(  # type: ignore[override]  # sb3-contrib's signature
        self, obs: th.Tensor, lstm_states: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor
    ) -> tuple[Distribution, tuple[th.Tensor, ...]]:
        with self._framed(obs):
            return super().get_distribution(obs, lstm_states, episode_starts)

    def evaluate_actions(  # type: ignore[override]  # sb3-contrib's signature
        self, obs: th.Tensor, actions: th.Tensor, lstm_states: RNNStates, episode_starts: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        with self._framed(obs):
            return super().evaluate_actions(obs, actions, lstm_states, episode_starts)

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> GoalFrameGaussian:
        if self._frame_obs is None:
            raise RuntimeError("RecurrentOffsetFramePolicy: an action distribution needs its observations")
        return offset_frame_distribution(self, self._frame_obs, latent_pi)
