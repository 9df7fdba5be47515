"""``formation_v0``: the formation ParallelEnv in PettingZoo's module convention.

>>> from rantzer_envs import formation_v0
>>> env = formation_v0.parallel_env(formation="square")
>>> observations, infos = env.reset(seed=0)

Keyword arguments are those of :data:`rantzer_envs.envs.formation.config.DEFAULT_KWARGS` (see
:class:`rantzer_envs.envs.formation.env.FormationEnv`); unknown keys raise ``ValueError``.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec
from pettingzoo.utils.env import AECEnv

from rantzer_envs.envs.formation.env import FormationEnv

metadata = FormationEnv.metadata

__all__ = ["FormationEnv", "env", "metadata", "parallel_env", "raw_env"]


def raw_env(**kwargs: Any) -> FormationEnv:
    """The unwrapped parallel env."""
    return FormationEnv(**kwargs)


def parallel_env(**kwargs: Any) -> FormationEnv:
    """The formation env as a PettingZoo ``ParallelEnv``."""
    return FormationEnv(**kwargs)


def env(**kwargs: Any) -> AECEnv[str, Any, Any]:
    """The turn-based (AEC) view, through ``parallel_to_aec``."""
    return parallel_to_aec(FormationEnv(**kwargs))
