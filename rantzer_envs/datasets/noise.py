"""Noise injection while recording: step the env with a perturbed action, keep the policy's own as a label.

A clone fitted to an expert's clean trajectories only ever sees the states the expert visits; its own small
errors take it off them, where it has no data (the compounding error of behaviour cloning). Recording with
``action_noise=sigma`` steps the env with ``clip(a + sigma * n, -1, 1)`` (``a`` the policy's action, ``n``
standard normal per component, seeded by the episode's seed), so the data cover states around the expert's
paths, and stores ``a`` as the label:

* the dataset's ``actions`` are the actions the env was **stepped with** (the noisy ones), so every
  transition is the env's own and offline RL on it is sound;
* ``infos["expert_action"]`` holds, at observation ``t + 1``, the policy's action on observation ``t``
  (``NaN`` at the reset observation, which no action preceded). Behaviour cloning pairs
  ``observations[:-1]`` with ``infos["expert_action"][1:]``.

The policy never sees the noise: it acts on the observation the perturbed trajectory reached. Without noise
(the default) nothing here is used and the infos carry no ``expert_action``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

#: Info key of the policy's (unperturbed) action.
EXPERT_ACTION = "expert_action"
#: Tag mixed into the per-episode noise seed (so the noise stream is not the env's own seed stream).
NOISE_STREAM = 0x4E015E


def check_action_noise(value: object) -> float:
    """``value`` as a noise scale: a finite float in ``[0, 1]`` (action units), else ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"action_noise={value!r}: must be a finite number in [0, 1] (std in action units)")
    if not 0.0 <= float(value) <= 1.0:
        raise ValueError(f"action_noise={value!r}: must be in [0, 1] (std in action units)")
    return float(value)


class ExpertActionLabel(gym.Wrapper[Any, Any, Any, Any]):
    """Adds ``info["expert_action"]``: the label set in :attr:`label` before each ``step`` (NaN at reset).

    Sits under ``minari.DataCollector``, which then records it with the other infos. Its ``spec`` is the
    wrapped env's, so the dataset's env spec (and ``recover_environment()``) is the plain env.
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.label = np.full(2, np.nan, dtype=np.float32)

    @property
    def spec(self) -> Any:  # type: ignore[override]
        return self.env.spec

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return obs, {**info, EXPERT_ACTION: np.full(2, np.nan, dtype=np.float32)}

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, EXPERT_ACTION: self.label.copy()}


class ActionNoise:
    """The perturbation of one recording: ``sigma`` and the :class:`ExpertActionLabel` it writes labels to."""

    def __init__(self, sigma: float, labeller: ExpertActionLabel) -> None:
        self.sigma = check_action_noise(sigma)
        self.labeller = labeller
        self.rng = np.random.default_rng()

    def start(self, seed: int) -> None:
        """Seed the noise of the episode reset with ``seed``."""
        self.rng = np.random.default_rng([NOISE_STREAM, seed])

    def perturb(self, action: np.ndarray) -> np.ndarray:
        """The action to step with; ``action`` becomes the label of this step."""
        self.labeller.label = np.asarray(action, dtype=np.float32).copy()
        noisy = action + self.sigma * self.rng.standard_normal(action.shape)
        return np.clip(noisy, -1.0, 1.0).astype(np.float32)
