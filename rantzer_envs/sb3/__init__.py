"""Stable-Baselines3 adapters (needs the ``train`` extra: ``pip install rantzer-envs[train]``).

* :class:`ParallelEnvVecEnv` -- a PettingZoo ``ParallelEnv`` as an SB3 ``VecEnv`` for parameter sharing
  (one slot per agent, several independently seeded env copies).
* :class:`GymVectorVecEnv` -- a ``gymnasium.vector.VectorEnv`` (e.g. the native batched RantzerNav env)
  as an SB3 ``VecEnv``, converting its autoreset mode to SB3's same-step autoreset.

Importing this package imports Stable-Baselines3; nothing else in :mod:`rantzer_envs` does.
"""

from __future__ import annotations

from rantzer_envs.sb3.batched_vec_env import BatchedFormationVecEnv
from rantzer_envs.sb3.parallel_vec_env import ParallelEnvVecEnv
from rantzer_envs.sb3.vector_vec_env import GymVectorVecEnv

__all__ = ["BatchedFormationVecEnv", "GymVectorVecEnv", "ParallelEnvVecEnv"]
