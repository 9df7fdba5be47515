"""A ``gymnasium.vector.VectorEnv`` as a Stable-Baselines3 ``VecEnv`` (same-step autoreset).

SB3 expects the observation returned with ``done=True`` to be the first observation of the next episode,
with the last one in ``infos[i]["terminal_observation"]``. Gymnasium vector envs declare how they reset in
``metadata["autoreset_mode"]``:

* ``SAME_STEP`` -- already SB3's convention; the final observation and info come in
  ``infos["final_obs"]`` / ``infos["final_info"]`` and are moved to the SB3 places.
* ``NEXT_STEP`` (Gymnasium's default) and ``DISABLED`` -- the done sub-envs are reset right away with
  ``reset(options={"reset_mask": done})`` (Gymnasium >= 1.1 API), which also clears a pending next-step
  reset, so no transition is lost or invented.

``infos[i]["TimeLimit.truncated"]`` is ``truncated and not terminated``. Batched info dicts (Gymnasium's
``key`` / ``_key`` mask layout) are split into one dict per sub-env.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)


def unbatch_info(info: dict[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """Split a Gymnasium batched info dict into ``num_envs`` per-sub-env dicts.

    Parameters
    ----------
    info : dict
        ``{key: values (num_envs, ...), "_key": mask (num_envs,)}``; nested dicts are split recursively.
        A key without a ``_key`` mask is taken as present for every sub-env.
    num_envs : int
        Batch size.

    Returns
    -------
    list of dict, length ``num_envs``
    """
    out: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    for key, value in info.items():
        if key.startswith("_") and key[1:] in info:
            continue
        mask = np.asarray(info.get(f"_{key}", np.ones(num_envs, dtype=bool)), dtype=bool)
        if isinstance(value, dict):
            parts = unbatch_info(value, num_envs)
            for i in np.flatnonzero(mask):
                out[i][key] = parts[i]
            continue
        for i in np.flatnonzero(mask):
            item = value[i]
            out[i][key] = item.item() if isinstance(item, np.generic) else item
    return out


class GymVectorVecEnv(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium ``VectorEnv``.

    Parameters
    ----------
    vector_env : gymnasium.vector.VectorEnv
        The batched env; its ``single_observation_space``/``single_action_space`` become the SB3 spaces and
        ``metadata["autoreset_mode"]`` (default ``NEXT_STEP``) selects the conversion.

    Notes
    -----
    ``reset()`` passes the per-env seeds set by :meth:`seed` (``seed + i`` for sub-env ``i``) as a list.
    ``get_attr``/``set_attr``/``env_method`` use the vector env's ``get_attr``/``set_attr``/``call`` when it
    has them (Sync/AsyncVectorEnv), otherwise the attribute of the vector env itself, repeated per slot.
    """

    def __init__(self, vector_env: VectorEnv) -> None:
        self.vector_env = vector_env
        n = int(vector_env.num_envs)
        super().__init__(n, vector_env.single_observation_space, vector_env.single_action_space)
        mode = vector_env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self.autoreset_mode = mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
        self.metadata = dict(vector_env.metadata)
        self.render_mode = getattr(vector_env, "render_mode", None)
        self._actions: np.ndarray | None = None

    def reset(self) -> VecEnvObs:
        """Reset all sub-envs (with the seeds of :meth:`seed`, used once); obs ``(num_envs, *obs_shape)``."""
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0]
        if any(o != options for o in self._options):
            raise ValueError("options: per-sub-env options differ; a VectorEnv reset takes one options dict")
        obs, info = self.vector_env.reset(seed=seeds, options=dict(options) or None)  # type: ignore[arg-type]
        self.reset_infos = unbatch_info(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store actions of shape ``(num_envs, *action_shape)``."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step, then convert the autoreset to SB3's same-step convention."""
        if self._actions is None:
            raise RuntimeError("step_wait called before step_async")
        obs, rewards, terminated, truncated, info = self.vector_env.step(self._actions)
        self._actions = None
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        dones = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            final_obs = info.pop("final_obs", None)
            info.pop("_final_obs", None)
            final_info = info.pop("final_info", {})
            info.pop("_final_info", None)
            step_infos = unbatch_info(info, self.num_envs)
            final_infos = unbatch_info(final_info, self.num_envs)
            infos = []
            for i in range(self.num_envs):
                if dones[i]:
                    if final_obs is None or final_obs[i] is None:
                        raise RuntimeError(f"sub-env {i}: done without infos['final_obs'] (SAME_STEP)")
                    self.reset_infos[i] = step_infos[i]
                    entry = dict(final_infos[i])
                    entry["terminal_observation"] = final_obs[i]
                else:
                    entry = step_infos[i]
                infos.append(entry)
        else:
            infos = unbatch_info(info, self.num_envs)
            if dones.any():
                terminal = np.array(obs, copy=True)
                obs, reset_info = self.vector_env.reset(options={"reset_mask": dones.copy()})
                reset_infos = unbatch_info(reset_info, self.num_envs)
                for i in np.flatnonzero(dones).tolist():
                    infos[i]["terminal_observation"] = terminal[i]
                    self.reset_infos[i] = reset_infos[i]
        for i in np.flatnonzero(dones).tolist():
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        """Close the vector env."""
        self.vector_env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """The vector env's ``render()`` output as one frame (or its sub-env frames if it returns a tuple)."""
        frames: Any = self.vector_env.render()
        if frames is None:
            return [None]
        if isinstance(frames, (tuple, list)):
            return list(frames)
        return [frames]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute per requested sub-env."""
        idx = list(self._get_indices(indices))
        if hasattr(self.vector_env, "get_attr"):
            values = self.vector_env.get_attr(attr_name)
            return [values[i] for i in idx]
        value = getattr(self.vector_env, attr_name)
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute on the requested sub-envs (all of them if the vector env has no ``set_attr``)."""
        idx = list(self._get_indices(indices))
        if hasattr(self.vector_env, "set_attr") and hasattr(self.vector_env, "get_attr"):
            values = list(self.vector_env.get_attr(attr_name))
            for i in idx:
                values[i] = value
            self.vector_env.set_attr(attr_name, values)
            return
        setattr(self.vector_env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the sub-envs (``VectorEnv.call``) or, failing that, of the vector env once."""
        idx = list(self._get_indices(indices))
        if hasattr(self.vector_env, "call"):
            results = self.vector_env.call(method_name, *method_args, **method_kwargs)
            return [results[i] for i in idx]
        result = getattr(self.vector_env, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Whether each requested sub-env is wrapped in ``wrapper_class`` (False for a native batched env)."""
        idx = list(self._get_indices(indices))
        envs = getattr(self.vector_env, "envs", None)
        if envs is None:
            return [False for _ in idx]
        from stable_baselines3.common.env_util import is_wrapped

        return [is_wrapped(envs[i], wrapper_class) for i in idx]
