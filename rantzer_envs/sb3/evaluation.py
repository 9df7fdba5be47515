"""Seeded episode-level evaluation of an SB3 model, run by the benchmark's own code (``rantzer bench``).

Episode ``e`` is reset with ``seeds[e]``: on RantzerNav the env's own random scene and start of that seed
(the ``random`` suite of ``rantzer bench``), on a formation the seeded random initial positions (formation
``random`` suite). The model acts deterministically on raw observations (``normalize_obs`` first, when
given), in the bench's batched env, cut into the bench's jobs of 100 episodes, and every episode ends with
the bench's outcome (``docs/bench.md``, "Outcomes"): ``success``, ``collision``, ``stalled`` (the stall
detector) or ``timeout`` (1000 steps, or the ``max_episode_steps`` / ``max_cycles`` of ``env_kwargs``). So
the figures a training run reports are those of ``rantzer bench`` on the same seeds, episode by episode
(``tests/sb3/test_one_evaluator.py``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from rantzer_envs.sb3.eval_result import EvalResult, Predictor
from rantzer_envs.sb3.make import formation_preset, formation_v1_preset

__all__ = ["BUDGET_KEYS", "EvalResult", "Predictor", "evaluate_episodes"]

#: Env keyword arguments that set the step budget rather than the env.
BUDGET_KEYS = ("max_episode_steps", "max_cycles")


class _Normalized:
    """A model acting on observations passed through ``normalize_obs`` first; batched, like SB3's ``predict``."""

    batched = True

    def __init__(self, model: Predictor, normalize_obs: Callable[[np.ndarray], np.ndarray] | None) -> None:
        self.model = model
        self.normalize_obs = normalize_obs

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> Any:
        obs = observation if self.normalize_obs is None else self.normalize_obs(np.asarray(observation))
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def _nav_version(env_id: str, kwargs: dict[str, Any]) -> int:
    from rantzer_envs.bench import check_env_version, env_id_version

    version = env_id_version(env_id)
    if version is None:
        raise ValueError(f"env_id={env_id!r}: must be a registered RantzerNav id or formation:PRESET")
    return check_env_version(kwargs.pop("version", version), "env_kwargs version")


def evaluate_episodes(
    model: Predictor,
    env_id: str,
    seeds: Sequence[int],
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    normalize_obs: Callable[[np.ndarray], np.ndarray] | None = None,
) -> EvalResult:
    """Run one deterministic episode per seed with the bench's runner and summarise the outcomes.

    Parameters
    ----------
    model : Predictor
        An SB3 model (``predict(obs (B, obs_dim)) -> (actions (B, act_dim), state)``).
    env_id : str
        A registered RantzerNav id (its version), ``formation:PRESET``, or ``formation_v1:PRESET`` (evaluated by
        :func:`~rantzer_envs.sb3.formation_v1_eval.evaluate_formation_v1` instead of the bench).
    seeds : sequence of int
        One reset seed per episode (non-empty); evaluations use the evaluation stream
        (:func:`rantzer_envs.seeding.evaluation_seeds`).
    env_kwargs : mapping, optional
        Env constructor keywords (the training env's); ``version`` overrides the id's, ``max_episode_steps``
        or ``max_cycles`` set the step budget.
    normalize_obs : callable, optional
        ``VecNormalize.normalize_obs`` of the training run, applied to observations ``(B, obs_dim)``.
    """
    from rantzer_envs.bench import (
        DEFAULT_MAX_STEPS,
        FORMATION_MAX_STEPS,
        PolicySpec,
        RunSettings,
        play,
        random_episodes,
    )

    if len(seeds) == 0:
        raise ValueError("seeds: must hold at least one seed")
    preset_v1 = formation_v1_preset(env_id)
    if preset_v1 is not None:  # the bench plays formation_v0: formation_v1 has its own evaluator
        from rantzer_envs.sb3.formation_v1_eval import evaluate_formation_v1

        return evaluate_formation_v1(model, preset_v1, seeds, env_kwargs=env_kwargs, normalize_obs=normalize_obs)
    t0 = time.perf_counter()
    kwargs = dict(env_kwargs or {})
    preset = formation_preset(env_id)
    budgets = [int(kwargs.pop(k)) for k in BUDGET_KEYS if k in kwargs]
    max_steps = budgets[0] if budgets else (FORMATION_MAX_STEPS if preset is not None else DEFAULT_MAX_STEPS)
    version = None if preset is not None else _nav_version(env_id, kwargs)
    env_args = tuple(sorted(kwargs.items()))
    formation = None
    if preset is not None:
        from rantzer_envs.scenes.formations import formation_spec

        formation = formation_spec(preset)
    episodes = random_episodes(seeds, env_args, 1 if version is None else version, formation)
    spec = PolicySpec(text="model", kind="module", target="model")
    settings = RunSettings(max_steps=max_steps, env_args=env_args)
    results = play(spec, episodes, settings, env_version=version, model=_Normalized(model, normalize_obs))
    outcomes = tuple(r.outcome for r in results)
    n = len(results)
    return EvalResult(
        episodes=n,
        success_rate=outcomes.count("success") / n,
        collision_rate=outcomes.count("collision") / n,
        stalled_rate=outcomes.count("stalled") / n,
        timeout_rate=outcomes.count("timeout") / n,
        mean_return=float(np.mean([r.episode_return for r in results])),
        mean_length=float(np.mean([r.steps for r in results])),
        seeds=(int(seeds[0]), int(seeds[-1])),
        wall_time_s=time.perf_counter() - t0,
        outcomes=outcomes,
    )
