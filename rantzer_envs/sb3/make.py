"""Build the SB3 training/evaluation VecEnv for a Gymnasium id or a ``formation:PRESET`` spec.

* ``formation:PRESET`` -> :class:`~rantzer_envs.sb3.ParallelEnvVecEnv` over ``n_envs`` copies of
  ``formation_v0.parallel_env(formation=PRESET, **env_kwargs)`` (shared policy; ``n_envs * N`` slots).
* ``formation_v1:PRESET`` -> :class:`~rantzer_envs.sb3.BatchedFormationVecEnv`: one batched
  ``formation_v1.batched_env(num_envs=n_envs, formation=PRESET, **env_kwargs)`` (the same slots, stepped at once);
  with ``env_kwargs["mix"]`` (a list of groups ``{n_copies, ...formation_v1 arguments}`` whose ``n_copies`` add
  up to ``n_envs``) a :class:`~rantzer_envs.sb3.mixed_vec_env.MixedFormationVecEnv` of one batched engine per
  group (the other ``env_kwargs`` are common to every group, but the mixed VecEnv's own training rewards,
  ``VEC_ENV_KEYS``: ``time_penalty``, ``precision_shaping``, ``clearance_shaping``), e.g. one team size per group.
* a Gymnasium id -> ``vec_env="native"`` (or ``"auto"`` when the id registers a ``vector_entry_point`` that
  :func:`sb3_compatible` accepts): :class:`~rantzer_envs.sb3.GymVectorVecEnv` over ``gymnasium.make_vec(id,
  n_envs, vectorization_mode="vector_entry_point")``; ``"dummy"``/``"subproc"`` (and ``"auto"`` otherwise):
  SB3's DummyVecEnv/SubprocVecEnv of single envs.

Every VecEnv is wrapped in ``VecMonitor`` (episode returns; SB3 logs ``is_success`` itself) and, when the
hyperparameters ask for it, ``VecNormalize``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecMonitor,
    VecNormalize,
)

from rantzer_envs.sb3.batched_vec_env import BatchedFormationVecEnv
from rantzer_envs.sb3.mixed_vec_env import VEC_ENV_KEYS, MixedFormationVecEnv, parse_mix
from rantzer_envs.sb3.parallel_vec_env import ParallelEnvVecEnv
from rantzer_envs.sb3.vector_vec_env import GymVectorVecEnv
from rantzer_envs.seeding import check_training_seed
from rantzer_envs.validation import is_int

FORMATION_PREFIX = "formation:"
FORMATION_V1_PREFIX = "formation_v1:"
#: The command-line spelling of the frozen formation_v0 (:func:`training_env_id`).
FORMATION_V0_PREFIX = "formation_v0:"


def formation_preset(env_id: str) -> str | None:
    """``"square"`` for ``"formation:square"``; None for a Gymnasium id."""
    if env_id.startswith(FORMATION_PREFIX):
        preset = env_id[len(FORMATION_PREFIX) :]
        if not preset:
            raise ValueError(f"env={env_id!r}: formation spec needs a preset, e.g. 'formation:square'")
        return preset
    return None


def formation_v1_preset(env_id: str) -> str | None:
    """``"square"`` for ``"formation_v1:square"``; None for any other spec."""
    if env_id.startswith(FORMATION_V1_PREFIX):
        preset = env_id[len(FORMATION_V1_PREFIX) :]
        if not preset:
            raise ValueError(f"env={env_id!r}: formation_v1 spec needs a preset, e.g. 'formation_v1:square'")
        return preset
    return None


def training_env_id(spec: str) -> str:
    """The env id a training run records for a command-line ``--env``: ``formation:PRESET`` is ``formation_v1``
    (``"formation_v1:PRESET"``), as every tool defaults to v1; ``formation_v0:PRESET`` is the frozen v0, recorded as
    ``"formation:PRESET"`` (the id of v0's hyperparameter blocks and of the checkpoint JSONs written before v1).
    Other ids are returned as they are."""
    if spec.startswith(FORMATION_V0_PREFIX):
        return FORMATION_PREFIX + spec[len(FORMATION_V0_PREFIX) :]
    if spec.startswith(FORMATION_PREFIX):
        return FORMATION_V1_PREFIX + spec[len(FORMATION_PREFIX) :]
    return spec


def env_file_stem(env_id: str) -> str:
    """A file-name-safe form of the env spec: ``formation:square`` -> ``formation-square``."""
    return env_id.replace(":", "-").replace("/", "-")


def formation_env_fn(preset: str, env_kwargs: Mapping[str, Any]) -> Callable[[], Any]:
    """``() -> formation_v0.parallel_env(formation=preset, **env_kwargs)``."""

    def make() -> Any:
        from rantzer_envs import formation_v0

        return formation_v0.parallel_env(formation=preset, **dict(env_kwargs))

    return make


def has_vector_entry_point(env_id: str) -> bool:
    """Whether the registered id declares a native ``vector_entry_point`` that can be imported."""
    entry = gym.spec(env_id).vector_entry_point
    if entry is None:
        return False
    if callable(entry):
        return True
    from gymnasium.envs.registration import load_env_creator

    try:
        load_env_creator(entry)
    except (ImportError, AttributeError):
        return False
    return True


def make_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    vec_env: str = "auto",
) -> VecEnv:
    """The monitored (not normalised) VecEnv; sub-env/copy ``k`` is seeded ``seed + k`` at the first reset.

    Parameters
    ----------
    env_id : str
        Gymnasium id, ``formation:PRESET`` or ``formation_v1:PRESET``.
    n_envs : int
        Parallel envs (``>= 1``); for a formation, env copies (each has ``N`` slots).
    seed : int
        Base seed: the reset seeds ``seed .. seed + n_envs - 1`` must stay below the evaluation stream
        (:func:`rantzer_envs.seeding.check_training_seed`), so no training reset uses an evaluation seed.
    env_kwargs : mapping, optional
        Passed to the env constructor.
    vec_env : {"auto", "native", "dummy", "subproc"}
        Vectorisation of a Gymnasium id (ignored for formations).
    """
    if not is_int(n_envs) or n_envs < 1:
        raise ValueError(f"n_envs={n_envs!r}: must be an integer >= 1")
    seed = check_training_seed(seed, n_envs)
    kwargs = dict(env_kwargs or {})
    preset = formation_preset(env_id)
    venv: VecEnv
    if preset is not None:
        venv = ParallelEnvVecEnv(formation_env_fn(preset, kwargs), n_copies=n_envs)
        venv.seed(seed)
        return VecMonitor(venv)
    preset_v1 = formation_v1_preset(env_id)
    if preset_v1 is not None and "mix" in kwargs:
        common = {k: v for k, v in kwargs.items() if k != "mix" and k not in VEC_ENV_KEYS}
        groups = parse_mix(kwargs["mix"], {"formation": preset_v1, **common})
        total = sum(n for n, _ in groups)
        if total != n_envs:
            raise ValueError(f"mix: the groups' n_copies add up to {total}, but n_envs={n_envs}; they must agree")
        venv = MixedFormationVecEnv(groups, **{k: kwargs[k] for k in VEC_ENV_KEYS if k in kwargs})
        venv.seed(seed)
        return VecMonitor(venv)
    if preset_v1 is not None:
        venv = BatchedFormationVecEnv(n_copies=n_envs, formation=preset_v1, **kwargs)
        venv.seed(seed)
        return VecMonitor(venv)
    kind = vec_env
    native = None
    if kind in ("auto", "native") and has_vector_entry_point(env_id):
        native = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
        if not sb3_compatible(native):
            if kind == "native":
                raise ValueError(
                    f"vec_env='native': {type(native).__name__} autoresets on the next step and does not "
                    "accept reset(options={'reset_mask': ...}), so SB3's same-step autoreset cannot be "
                    "produced exactly"
                )
            native.close()
            native = None
    if kind == "native" and native is None:
        raise ValueError(f"vec_env='native': {env_id!r} registers no importable vector_entry_point")
    if native is not None:
        venv = GymVectorVecEnv(native)
    elif kind == "auto":
        venv = DummyVecEnv([single_env_fn(env_id, kwargs) for _ in range(n_envs)])
    elif kind in ("dummy", "subproc"):
        fns = [single_env_fn(env_id, kwargs) for _ in range(n_envs)]
        venv = DummyVecEnv(fns) if kind == "dummy" else SubprocVecEnv(fns)
    else:
        raise ValueError(f"vec_env={vec_env!r}: must be one of auto, native, dummy, subproc")
    venv.seed(seed)
    return VecMonitor(venv)


def sb3_compatible(vector_env: gym.vector.VectorEnv) -> bool:
    """Whether :class:`GymVectorVecEnv` can convert ``vector_env`` exactly.

    True for ``SAME_STEP`` autoreset; for ``NEXT_STEP``/``DISABLED`` the env must accept
    ``reset(options={"reset_mask": mask})`` (Gymnasium >= 1.1). Probing resets the env twice (an unseeded env
    draws from its generator; the training run reseeds it at its first reset).
    """
    mode = vector_env.metadata.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
    if mode in (gym.vector.AutoresetMode.SAME_STEP, "same-step"):
        return True
    vector_env.reset()
    try:
        vector_env.reset(options={"reset_mask": np.ones(vector_env.num_envs, dtype=bool)})
    except (ValueError, TypeError, KeyError):
        return False
    return True


def single_env_fn(env_id: str, kwargs: dict[str, Any]) -> Callable[[], gym.Env]:
    """``() -> gymnasium.make(env_id, **kwargs)``, usable in SubprocVecEnv workers."""

    def make() -> gym.Env:
        import rantzer_envs  # noqa: F401  (registers the envs in SubprocVecEnv workers)

        return gym.make(env_id, **kwargs)

    return make


def wrap_normalize(venv: VecEnv, normalize: Mapping[str, Any] | None, *, training: bool) -> VecEnv:
    """``VecNormalize(venv, **normalize)`` (reward normalisation off for evaluation), or ``venv`` for None."""
    if normalize is None:
        return venv
    kwargs = dict(normalize)
    if not training:
        kwargs["norm_reward"] = False
    wrapped = VecNormalize(venv, **kwargs)
    wrapped.training = training
    return wrapped
