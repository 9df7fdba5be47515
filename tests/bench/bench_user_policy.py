"""A user's policy for the ``module:callable`` tests: head straight for the goal at full speed.

It decodes only the goal field of the observation (``q* - q`` in the first two entries, see
``NavObservationLayout``), so it ignores obstacles: on ``paper-fig1`` it collides with the middle disc.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class StraightToGoal:
    """SB3-style ``predict`` for one observation ``(D,)`` (not batched: stepped one env at a time)."""

    def __init__(self) -> None:
        self.calls = 0

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim != 1:
            raise ValueError(f"StraightToGoal takes one observation, got shape {obs.shape}")
        self.calls += 1
        goal = obs[:2]
        norm = float(np.linalg.norm(goal))
        return (goal / norm if norm > 0 else np.zeros(2)).astype(np.float32), state


class BatchedStraightToGoal(StraightToGoal):
    """The same for a batch ``(B, D)``; ``batched = True`` tells the bench to use the batched env."""

    batched = True

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float64)
        goal = obs[..., :2]
        norm = np.linalg.norm(goal, axis=-1, keepdims=True)
        return (goal / np.maximum(norm, 1e-12)).astype(np.float32), state


def make_policy() -> StraightToGoal:
    """A factory: ``bench_user_policy:make_policy`` is called to get the policy object."""
    return StraightToGoal()


NOT_A_POLICY = 42
