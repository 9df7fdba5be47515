"""The batched formation_v1 as a Stable-Baselines3 ``VecEnv``, for parameter sharing: one slot per robot.

:class:`BatchedFormationVecEnv` steps ``formation_v1.batched_env(num_envs=B, autoreset=False, ...)`` once per
``step``: slot ``b * N + j`` is robot ``j`` of copy ``b`` (the slot order of
:class:`~rantzer_envs.sb3.ParallelEnvVecEnv`, which steps ``B`` ``parallel_env`` copies one after another and gives
the same observations, rewards and dones for the same seeds). As SB3 expects, a copy that ended is reset at the
same step: its slots' ``infos[i]["terminal_observation"]`` hold the last observation,
``infos[i]["TimeLimit.truncated"]`` says whether the episode was cut by the time limit (so SB3 bootstraps
through it) and ``infos[i]["is_success"]`` whether the team reached its goal. Copy ``b`` is seeded ``seed + b``
at the first reset after :meth:`BatchedFormationVecEnv.seed`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from rantzer_envs import formation_v1
from rantzer_envs.sb3.slot_vec_env import SlotVecEnv
from rantzer_envs.validation import is_int


class BatchedFormationVecEnv(SlotVecEnv):
    """Parameter-sharing VecEnv over the batched formation_v1 (``num_envs = n_copies * N`` slots).

    Parameters
    ----------
    n_copies : int
        ``B``, the copies of the formation stepped together (>= 1).
    seed : int or None
        If given, copy ``b`` is reset with seed ``seed + b`` at the first :meth:`reset`.
    kernels : {"auto", "numpy", "numba"}
        The engine's step kernels.
    **env_kwargs
        The arguments of ``formation_v1.parallel_env``.

    Notes
    -----
    Observations have shape ``(n_copies * N, D)`` (float32), actions ``(n_copies * N, 2)``, rewards and dones
    ``(n_copies * N,)``. ``get_attr``/``set_attr``/``env_method`` act on the one batched engine (``engine``)
    and repeat its answer for each requested slot.
    """

    def __init__(self, n_copies: int = 1, seed: int | None = None, kernels: str = "auto", **env_kwargs: Any) -> None:
        if not is_int(n_copies) or n_copies < 1:
            raise ValueError(f"n_copies={n_copies!r}: must be an integer >= 1")
        self.engine = formation_v1.batched_env(num_envs=int(n_copies), kernels=kernels, autoreset=False, **env_kwargs)
        self.n_copies = int(n_copies)
        self.n_agents = int(self.engine.num_agents)
        self.agents: tuple[str, ...] = tuple(self.engine.possible_agents)
        super().__init__(
            self.n_copies * self.n_agents, self.engine.single_observation_space, self.engine.single_action_space
        )
        self.render_mode = None
        self._seed: int | None = None
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed copy ``b`` with ``seed + b`` at the next :meth:`reset`; the seed of each slot's copy."""
        self._seed = None if seed is None else int(seed)
        return [None if seed is None else int(seed) + i // self.n_agents for i in range(self.num_envs)]

    def reset(self) -> VecEnvObs:
        """Reset every copy; observations ``(num_envs, D)``."""
        obs, _ = self.engine.reset(seed=self._seed)
        self._seed = None
        self._reset_seeds()
        self._reset_options()
        return self._flat(obs)

    def step_wait(self) -> VecEnvStepReturn:
        """One step of every copy; the copies that ended are reset at once (SB3's convention)."""
        taken = self._take_actions()
        actions = taken.reshape(self.n_copies, self.n_agents, *taken.shape[1:])
        obs, rewards, terminated, truncated, infos = self.engine.step(actions)
        ended = np.asarray(terminated | truncated, dtype=bool)
        dones = np.repeat(ended, self.n_agents)
        slot_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if ended.any():
            last = np.array(obs, copy=True)
            success = np.asarray(infos["is_success"], dtype=bool)
            for b in np.flatnonzero(ended):
                cut = bool(truncated[b]) and not bool(terminated[b])
                for j in range(self.n_agents):
                    slot_infos[b * self.n_agents + j] = {
                        "terminal_observation": last[b, j],
                        "TimeLimit.truncated": cut,
                        "is_success": bool(success[b]),
                    }
            obs = self.engine.reset_rows(ended)
        flat_rewards = np.asarray(rewards, dtype=np.float32).reshape(self.num_envs)
        return self._flat(obs), flat_rewards, dones, slot_infos

    def _flat(self, obs: np.ndarray) -> np.ndarray:
        """``(B, N, D)`` -> a new ``(B * N, D)`` array."""
        return np.array(obs, dtype=np.float32).reshape(self.num_envs, -1)

    def close(self) -> None:
        """Nothing to release (one in-process engine)."""

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No frames: the batched engine does not render."""
        return [None] * self.n_copies

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``getattr(engine, attr_name)`` for each requested slot."""
        value = getattr(self.engine, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` on the engine (every slot shares it)."""
        setattr(self.engine, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call ``engine.method_name`` once; its result is repeated for each requested slot."""
        result = getattr(self.engine, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """False for every slot: the engine has no Gymnasium wrappers."""
        return [False for _ in self._get_indices(indices)]
