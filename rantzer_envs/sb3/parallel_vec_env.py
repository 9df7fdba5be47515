"""A PettingZoo ``ParallelEnv`` as a Stable-Baselines3 ``VecEnv``, for parameter sharing.

Every agent of every env copy is one VecEnv slot: with ``n_copies`` copies of an env with agents
``a_0 .. a_{N-1}``, slot ``k * N + j`` is agent ``a_j`` of copy ``k``. One policy therefore acts for
all agents (a shared policy). Unlike SuperSuit's ``pettingzoo_env_to_vec_env_v1`` +
``concat_vec_envs_v1`` path, this adapter

* seeds copy ``k`` with ``seed + k`` (SuperSuit's copies are identical),
* implements ``seed``/``set_options``/``env_method``/``get_attr``/``set_attr`` of SB3 >= 2.0,
* reports ``infos[i]["TimeLimit.truncated"]`` (truncated and not terminated) so that SB3 bootstraps
  through time-limit truncations instead of treating them as terminations, and
* keeps ``infos[i]["terminal_observation"]`` and autoresets the copy at the same step (SB3's convention).

All agents of a copy must end their episode at the same step (a team task such as the formation env);
an env in which agents leave one at a time raises ``RuntimeError``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from copy import deepcopy
from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo.utils.env import ParallelEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)
from stable_baselines3.common.vec_env.util import dict_to_obs, obs_space_info

from rantzer_envs.sb3.slot_vec_env import SlotVecEnv
from rantzer_envs.validation import is_int


class ParallelEnvVecEnv(SlotVecEnv):
    """Parameter-sharing VecEnv over ``n_copies`` copies of a PettingZoo parallel env.

    Parameters
    ----------
    env_fn : callable
        ``env_fn() -> ParallelEnv``; called ``n_copies`` times and must return a new env each time.
        Every agent must have the same observation and action space.
    n_copies : int
        Number of independent env copies (>= 1). ``num_envs = n_copies * len(possible_agents)``.
    seed : int or None
        If given, copy ``k`` is reset with seed ``seed + k`` at the first :meth:`reset` (same as calling
        :meth:`seed` first). Later episodes of a copy continue its own random stream.

    Notes
    -----
    Observations have shape ``(num_envs, *obs_shape)``, actions ``(num_envs, *action_shape)``, rewards and
    dones ``(num_envs,)``. ``get_attr``/``env_method`` act on the copy that owns each requested slot;
    ``env_method`` calls each distinct copy once and repeats its result for that copy's slots.
    """

    def __init__(self, env_fn: Callable[[], ParallelEnv], n_copies: int = 1, seed: int | None = None) -> None:
        if not is_int(n_copies) or n_copies < 1:
            raise ValueError(f"n_copies={n_copies!r}: must be an integer >= 1")
        self.envs: list[ParallelEnv] = [env_fn() for _ in range(int(n_copies))]
        if len({id(e) for e in self.envs}) != len(self.envs):
            raise ValueError("env_fn: returned the same env instance twice; it must build a new env per call")
        first = self.envs[0]
        self.agents: tuple[str, ...] = tuple(first.possible_agents)
        if not self.agents:
            raise ValueError("env_fn: the env has no possible_agents")
        obs_space = first.observation_space(self.agents[0])
        act_space = first.action_space(self.agents[0])
        for k, env in enumerate(self.envs):
            if tuple(env.possible_agents) != self.agents:
                raise ValueError(f"env copy {k}: possible_agents {env.possible_agents} differ from copy 0")
            for agent in self.agents:
                if env.observation_space(agent) != obs_space or env.action_space(agent) != act_space:
                    raise ValueError(
                        f"agent {agent!r}: observation/action space differs from agent {self.agents[0]!r}; "
                        "parameter sharing needs identical spaces"
                    )
        self.n_agents = len(self.agents)
        self.n_copies = int(n_copies)
        super().__init__(self.n_copies * self.n_agents, obs_space, act_space)
        self.metadata = getattr(first, "metadata", {})
        self.render_mode = getattr(first, "render_mode", None)
        self.keys, shapes, dtypes = obs_space_info(obs_space)
        self._buf_obs = {k: np.zeros((self.num_envs, *shapes[k]), dtype=dtypes[k]) for k in self.keys}
        self._copy_seeds: list[int | None] = [None] * self.n_copies
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    # -- seeding and options -------------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed copy ``k`` with ``seed + k`` at the next :meth:`reset`.

        Returns
        -------
        list of int or None, length ``num_envs``
            The seed of the copy that owns each slot.
        """
        if seed is None:
            self._copy_seeds = [None] * self.n_copies
        else:
            self._copy_seeds = [int(seed) + k for k in range(self.n_copies)]
        return [self._copy_seeds[i // self.n_agents] for i in range(self.num_envs)]

    def _copy_options(self, k: int) -> dict[str, Any]:
        slot_options = self._options[k * self.n_agents : (k + 1) * self.n_agents]
        if any(o != slot_options[0] for o in slot_options):
            raise ValueError(f"options: the slots of env copy {k} got different options; a copy resets once")
        return slot_options[0]

    # -- core API ------------------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        """Reset every copy; returns observations of shape ``(num_envs, *obs_shape)``."""
        for k, env in enumerate(self.envs):
            options = self._copy_options(k)
            obs, infos = env.reset(seed=self._copy_seeds[k], options=options or None)
            self._store_reset(k, obs, infos)
        self._copy_seeds = [None] * self.n_copies
        self._reset_seeds()
        self._reset_options()
        return self._obs_from_buf()

    def step_wait(self) -> VecEnvStepReturn:
        """Step every copy; done copies are reset at once (their final obs is in ``terminal_observation``)."""
        actions = self._stored_actions()
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for k, env in enumerate(self.envs):
            base = k * self.n_agents
            action_dict = {a: actions[base + j] for j, a in enumerate(self.agents)}
            obs, rew, term, trunc, info = env.step(action_dict)
            ended = [bool(term.get(a, False) or trunc.get(a, False)) for a in self.agents]
            if any(ended) and not all(ended):
                early = [a for a, e in zip(self.agents, ended) if e]
                raise RuntimeError(
                    f"env copy {k}: agents {early} ended their episode before the others; "
                    "ParallelEnvVecEnv needs all agents to end together"
                )
            copy_done = all(ended)
            for j, agent in enumerate(self.agents):
                i = base + j
                rewards[i] = float(rew[agent])
                infos[i] = dict(info.get(agent, {}))
                dones[i] = copy_done
                if copy_done:
                    terminated = bool(term.get(agent, False))
                    infos[i]["TimeLimit.truncated"] = bool(trunc.get(agent, False)) and not terminated
                    infos[i]["terminal_observation"] = deepcopy(obs[agent])
                else:
                    self._save_obs(i, obs[agent])
            if copy_done:
                new_obs, new_infos = env.reset()
                self._store_reset(k, new_obs, new_infos)
        self._actions = None
        return self._obs_from_buf(), rewards, dones, infos

    def close(self) -> None:
        """Close every copy."""
        for env in self.envs:
            env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One ``render()`` frame per env copy (length ``n_copies``), for ``render_mode="rgb_array"``."""
        return [env.render() for env in self.envs]

    # -- attribute access ----------------------------------------------------------------------------
    def _copy_of_slots(self, indices: VecEnvIndices) -> list[int]:
        return [i // self.n_agents for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``getattr(copy, attr_name)`` of the copy owning each requested slot."""
        return [getattr(self.envs[k], attr_name) for k in self._copy_of_slots(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` on every copy that owns one of the requested slots."""
        for k in sorted(set(self._copy_of_slots(indices))):
            setattr(self.envs[k], attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call ``method_name`` once per distinct copy; its result is repeated for each requested slot."""
        copies = self._copy_of_slots(indices)
        results = {}
        for k in dict.fromkeys(copies):
            results[k] = getattr(self.envs[k], method_name)(*method_args, **method_kwargs)
        return [results[k] for k in copies]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Whether the copy owning each slot has ``wrapper_class`` in its ``.env`` chain."""
        return [_has_wrapper(self.envs[k], wrapper_class) for k in self._copy_of_slots(indices)]

    # -- buffers -------------------------------------------------------------------------------------
    def _store_reset(self, k: int, obs: dict[str, Any], infos: dict[str, Any]) -> None:
        for j, agent in enumerate(self.agents):
            self._save_obs(k * self.n_agents + j, obs[agent])
            self.reset_infos[k * self.n_agents + j] = dict(infos.get(agent, {}))

    def _save_obs(self, i: int, obs: Any) -> None:
        for key in self.keys:
            self._buf_obs[key][i] = obs if key is None else obs[key]

    def _obs_from_buf(self) -> VecEnvObs:
        return dict_to_obs(self.observation_space, deepcopy(self._buf_obs))


def _has_wrapper(env: object, wrapper_class: type) -> bool:
    """Whether ``wrapper_class`` occurs in the ``env.env.env...`` chain (cycle-safe)."""
    seen: set[int] = set()
    current: object | None = env
    while current is not None and id(current) not in seen:
        if isinstance(current, wrapper_class):
            return True
        seen.add(id(current))
        current = getattr(current, "env", None)
    return False
