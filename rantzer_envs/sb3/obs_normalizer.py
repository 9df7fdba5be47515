"""Bake ``VecNormalize`` observation statistics into an SB3 policy, so a checkpoint acts on raw observations.

Training with ``VecNormalize(norm_obs=True)`` gives a model that expects normalised observations; anyone
who loads the ``.zip`` alone (``PPO.load(path).predict(raw_obs)``, ``rantzer bench --policy sb3:PPO:path``)
would feed it raw ones. :func:`bake_obs_normalization` swaps the policy's (parameter-free)
``FlattenExtractor`` for
:class:`NormalizedFlatten`, which applies exactly VecNormalize's map

.. math:: \\mathrm{clip}((o - \\mu) / \\sqrt{\\sigma^2 + \\epsilon}, -c, c)

with the statistics frozen as constructor arguments. They are stored in the zip's ``policy_kwargs`` (not in
the state dict), so the network weights load unchanged and the file stays self-contained. A baked model must
not be trained further inside ``VecNormalize`` (that would normalise twice).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from stable_baselines3.common.vec_env import VecNormalize


class NormalizedFlatten(BaseFeaturesExtractor):
    """Flatten after VecNormalize's fixed observation normalisation.

    Parameters
    ----------
    observation_space : gymnasium.spaces.Box
        Shape ``(D,)`` (or any shape; ``mean``/``var`` have its size).
    mean, var : sequence of float
        Running mean and variance of the observations, length ``D``.
    clip_obs : float
        ``c`` (``> 0``).
    epsilon : float
        ``eps`` added to the variance (``>= 0``).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        mean: Sequence[float],
        var: Sequence[float],
        clip_obs: float,
        epsilon: float,
    ) -> None:
        size = int(np.prod(observation_space.shape)) if observation_space.shape else 0
        super().__init__(observation_space, size)
        mean_a = np.asarray(mean, dtype=np.float64).reshape(-1)
        var_a = np.asarray(var, dtype=np.float64).reshape(-1)
        if mean_a.shape != (size,) or var_a.shape != (size,):
            raise ValueError(
                f"mean/var: must have {size} entries (the observation size), got {mean_a.size}/{var_a.size}"
            )
        if np.any(var_a < 0) or not np.all(np.isfinite(mean_a)) or not np.all(np.isfinite(var_a)):
            raise ValueError("var: must be finite and >= 0, and mean finite")
        if not clip_obs > 0:
            raise ValueError(f"clip_obs={clip_obs!r}: must be > 0")
        if not epsilon >= 0:
            raise ValueError(f"epsilon={epsilon!r}: must be >= 0")
        self.clip_obs = float(clip_obs)
        self.flatten = th.nn.Flatten()
        self.register_buffer("mean", th.as_tensor(mean_a, dtype=th.float32), persistent=False)
        self.register_buffer(
            "inv_std", th.as_tensor(1.0 / np.sqrt(var_a + epsilon), dtype=th.float32), persistent=False
        )

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """``(B, *obs_shape)`` -> normalised ``(B, D)``."""
        x = self.flatten(observations)
        return th.clamp((x - self.mean) * self.inv_std, -self.clip_obs, self.clip_obs)


def bake_obs_normalization(model: BaseAlgorithm, vec_normalize: VecNormalize) -> dict[str, Any]:
    """Make ``model`` (re)load with ``vec_normalize``'s observation statistics built into its policy.

    Sets ``model.policy_kwargs["features_extractor_class"] = NormalizedFlatten`` with the statistics as
    ``features_extractor_kwargs``; save the model afterwards and load it back to get the baked policy. Only
    ``Box`` observations with SB3's default ``FlattenExtractor`` are supported.

    Returns
    -------
    dict
        The ``features_extractor_kwargs`` written (mean, var, clip_obs, epsilon).
    """
    if not vec_normalize.norm_obs:
        raise ValueError("vec_normalize.norm_obs=False: there are no observation statistics to bake")
    if not isinstance(model.observation_space, spaces.Box):
        raise ValueError(f"observation_space={model.observation_space}: only Box observations can be baked")
    current = model.policy_kwargs.get("features_extractor_class", FlattenExtractor)
    if current is not FlattenExtractor:
        raise ValueError(f"features_extractor_class={current.__name__}: only FlattenExtractor can be baked")
    rms: Any = vec_normalize.obs_rms
    kwargs = {
        "mean": [float(x) for x in np.asarray(rms.mean).reshape(-1)],
        "var": [float(x) for x in np.asarray(rms.var).reshape(-1)],
        "clip_obs": float(vec_normalize.clip_obs),
        "epsilon": float(vec_normalize.epsilon),
    }
    model.policy_kwargs = {
        **model.policy_kwargs,
        "features_extractor_class": NormalizedFlatten,
        "features_extractor_kwargs": kwargs,
    }
    return kwargs
