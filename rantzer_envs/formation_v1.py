"""``formation_v1``: the formation in a world of obstacles and walls, in PettingZoo's module convention.

>>> from rantzer_envs import formation_v1
>>> env = formation_v1.parallel_env(formation="square", obstacles=8)
>>> observations, infos = env.reset(seed=0)
>>> batch = formation_v1.batched_env(num_envs=64, formation="square", obstacles=8)
>>> obs, infos = batch.reset(seed=0)  # (64, 4, D); row b plays parallel_env's reset(seed=0 + b)

Keyword arguments are those of :data:`rantzer_envs.envs.formation.v1.config.DEFAULT_KWARGS` (see
:class:`rantzer_envs.envs.formation.v1.parallel.FormationV1Env`); unknown keys raise ``ValueError``.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.env import AECEnv

from rantzer_envs.envs.formation.v1.engine import FormationBatch
from rantzer_envs.envs.formation.v1.parallel import FormationV1Env

metadata = FormationV1Env.metadata

__all__ = ["FormationBatch", "FormationV1Env", "batched_env", "env", "metadata", "parallel_env", "raw_env"]


def raw_env(**kwargs: Any) -> FormationV1Env:
    """The unwrapped parallel env."""
    return FormationV1Env(**kwargs)


def parallel_env(**kwargs: Any) -> FormationV1Env:
    """The formation env as a PettingZoo ``ParallelEnv``."""
    return FormationV1Env(**kwargs)


def env(**kwargs: Any) -> AECEnv[str, Any, Any]:
    """The turn-based (AEC) view, through ``parallel_to_aec``."""
    return parallel_to_aec(FormationV1Env(**kwargs))


def batched_env(num_envs: int, kernels: str = "auto", autoreset: bool = True, **kwargs: Any) -> FormationBatch:
    """``num_envs`` copies stepped at once: arrays ``(B, N, ...)`` in and out (:class:`FormationBatch`)."""
    return FormationBatch(num_envs=num_envs, kernels=kernels, autoreset=autoreset, **kwargs)
