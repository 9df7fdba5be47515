"""The action buffer shared by the package's SB3 VecEnvs: one slot per robot, ``step_async`` stores the actions
of every slot and ``step_wait`` takes them."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv


class SlotVecEnv(VecEnv):
    """A :class:`VecEnv` that keeps the actions of :meth:`step_async` for its ``step_wait``."""

    _actions: np.ndarray | None = None

    def step_async(self, actions: np.ndarray) -> None:
        """Store actions ``(num_envs, *action_shape)`` for :meth:`step_wait`."""
        actions = np.asarray(actions)
        if actions.shape[:1] != (self.num_envs,):
            raise ValueError(f"actions: shape {actions.shape}, must start with num_envs={self.num_envs}")
        self._actions = actions

    def _stored_actions(self) -> np.ndarray:
        """The stored actions (``RuntimeError`` before any :meth:`step_async`)."""
        if self._actions is None:
            raise RuntimeError("step_wait called before step_async")
        return self._actions

    def _take_actions(self) -> np.ndarray:
        """The stored actions, cleared."""
        actions = self._stored_actions()
        self._actions = None
        return actions
