"""Several batched formation_v1 engines (each its own ``N``, task, world) behind one SB3 ``VecEnv``.

A batched engine plays one team size; a policy shared across team sizes trains on several at once.
:class:`MixedFormationVecEnv` puts :class:`~rantzer_envs.sb3.BatchedFormationVecEnv` groups side by side: the
slots of group 0 first (copy-major, as in each group), then those of group 1, and so on. Every group must give
observations of one size (fix ``max_degree``, ``max_sensed``, ``max_obstacles`` and, to mix the shape and goal
tasks, ``goal_flag=True``); the observation space is the union of the groups' boxes. Group ``g``'s copy ``b`` is
seeded ``seed + offset_g + b`` (``offset_g`` the copies of the groups before it), so no two copies share a seed.

``time_penalty`` (training only) is subtracted from every slot's reward at every step. The env's formation and goal
terms are potential differences, whose sum over an episode does not depend on how fast the team moves (and the
success bonus, hundreds of steps ahead, is discounted away): without a cost of time a learner is as well off
creeping as moving, and creeping touches nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from rantzer_envs.sb3.batched_vec_env import BatchedFormationVecEnv
from rantzer_envs.sb3.slot_vec_env import SlotVecEnv
from rantzer_envs.validation import is_int


def parse_mix(mix: object, common: Mapping[str, Any]) -> list[tuple[int, dict[str, Any]]]:
    """``[(n_copies, env_kwargs), ...]`` of a mix: a list of mappings, each ``n_copies`` (>= 1) and the
    ``formation_v1`` arguments of that group (over ``common``); ``ValueError`` naming the bad entry."""
    if not isinstance(mix, (list, tuple)) or not mix:
        raise ValueError(f"mix={mix!r}: must be a non-empty list of groups {{n_copies: int, ...env kwargs}}")
    out = []
    for k, group in enumerate(mix):
        if not isinstance(group, Mapping) or "n_copies" not in group:
            raise ValueError(f"mix[{k}]={group!r}: must be a mapping with n_copies and formation_v1 arguments")
        n = group["n_copies"]
        if not is_int(n) or n < 1:
            raise ValueError(f"mix[{k}].n_copies={n!r}: must be an integer >= 1")
        kwargs = {**dict(common), **{key: v for key, v in group.items() if key != "n_copies"}}
        out.append((int(n), kwargs))
    return out


class MixedFormationVecEnv(SlotVecEnv):
    """Parameter-sharing VecEnv over several batched formation_v1 engines (module docstring).

    Parameters
    ----------
    groups : sequence of (n_copies, env_kwargs)
        Each a :class:`BatchedFormationVecEnv` of ``n_copies`` copies of ``formation_v1.parallel_env(**env_kwargs)``.
    seed : int or None
        Base seed of the first reset.
    kernels : {"auto", "numpy", "numba"}
    time_penalty : float
        Subtracted from every reward (``>= 0``; module docstring).
    """

    def __init__(
        self,
        groups: Sequence[tuple[int, Mapping[str, Any]]],
        seed: int | None = None,
        kernels: str = "auto",
        time_penalty: float = 0.0,
    ) -> None:
        if isinstance(time_penalty, bool) or not isinstance(time_penalty, (int, float)) or not time_penalty >= 0:
            raise ValueError(f"time_penalty={time_penalty!r}: must be a number >= 0")
        self.time_penalty = float(time_penalty)
        if not groups:
            raise ValueError("groups: must hold at least one (n_copies, env_kwargs) group")
        self.groups = [BatchedFormationVecEnv(n_copies=n, kernels=kernels, **dict(kw)) for n, kw in groups]
        self.group_kwargs = [dict(kw) for _, kw in groups]
        sizes = {g.observation_space.shape for g in self.groups}
        if len(sizes) != 1:
            detail = ", ".join(f"group {k}: {g.observation_space.shape}" for k, g in enumerate(self.groups))
            raise ValueError(
                f"groups: observation sizes differ ({detail}); fix max_degree, max_sensed, max_obstacles and set "
                "goal_flag=True to mix the shape and goal tasks"
            )
        boxes = [g.observation_space for g in self.groups]
        low = np.min([b.low for b in boxes], axis=0)  # type: ignore[attr-defined]
        high = np.max([b.high for b in boxes], axis=0)  # type: ignore[attr-defined]
        space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        counts = [g.num_envs for g in self.groups]
        self._bounds = np.concatenate([[0], np.cumsum(counts)]).astype(int)
        self._copy_offsets = np.concatenate([[0], np.cumsum([g.n_copies for g in self.groups])]).astype(int)
        super().__init__(int(self._bounds[-1]), space, self.groups[0].action_space)
        self.render_mode = None
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    @property
    def n_copies(self) -> int:
        """All copies of all groups."""
        return int(self._copy_offsets[-1])

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed group ``g``'s copy ``b`` with ``seed + offset_g + b`` at the next reset; each slot's seed."""
        out: list[int | None] = []
        for g, group in enumerate(self.groups):
            out.extend(group.seed(None if seed is None else int(seed) + int(self._copy_offsets[g])))
        return out

    def reset(self) -> VecEnvObs:
        """Reset every group; observations ``(num_envs, D)``."""
        obs = np.concatenate([np.asarray(g.reset()) for g in self.groups], axis=0)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        """One step of every group (each resets its ended copies at once, SB3's convention)."""
        acts = self._take_actions()
        obs: list[np.ndarray] = []
        rewards, dones, infos = [], [], []
        for g, group in enumerate(self.groups):
            group.step_async(acts[self._bounds[g] : self._bounds[g + 1]])
            o, r, d, i = group.step_wait()
            obs.append(np.asarray(o))
            rewards.append(r)
            dones.append(d)
            infos.extend(i)
        reward = np.concatenate(rewards) - np.float32(self.time_penalty)
        return np.concatenate(obs), reward, np.concatenate(dones), infos

    def close(self) -> None:
        for g in self.groups:
            g.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.n_copies

    def _where(self, indices: VecEnvIndices) -> list[tuple[int, int]]:
        """(group, slot within the group) of each requested slot."""
        out = []
        for i in self._get_indices(indices):
            g = int(np.searchsorted(self._bounds, i, side="right")) - 1
            out.append((g, int(i) - int(self._bounds[g])))
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the engine of each requested slot's group."""
        return [getattr(self.groups[g].engine, attr_name) for g, _ in self._where(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` on the engines of the requested slots' groups."""
        for g in sorted({g for g, _ in self._where(indices)}):
            setattr(self.groups[g].engine, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call the method once per group of the requested slots; its result repeated for each slot."""
        results: dict[int, Any] = {}
        out = []
        for g, _ in self._where(indices):
            if g not in results:
                results[g] = getattr(self.groups[g].engine, method_name)(*method_args, **method_kwargs)
            out.append(results[g])
        return out

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
