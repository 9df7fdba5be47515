"""Seeded episode-level evaluation of an SB3 model on formation_v1, on the batched engine (one copy per seed).

Episode ``e`` is ``formation_v1.parallel_env(formation=PRESET, **env_kwargs).reset(seed=seeds[e])``: the env's own
episode of that seed (shape, obstacle field, goal and start). All episodes run at once, one engine row each;
the model acts deterministically for every robot (the shared policy), on raw observations (``normalize_obs``
first, when given), until every row has ended once (success, ``terminate_on_collision``, or ``max_cycles``).
Outcomes, per episode:

* ``collision``: some robot was held back by a contact (the env's ``collision`` flag) at some step;
* ``success``: otherwise, the team reached its shape (and its goal, ``task="goal"``);
* ``timeout``: otherwise (the episode was truncated).

``stalled`` is not detected (its rate is 0). The benchmark (``rantzer bench --env formation``) plays
formation_v0; this is the evaluation of policies trained on formation_v1 (``baselines/train.py --env
formation_v1:PRESET``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from rantzer_envs import formation_v1
from rantzer_envs.sb3.eval_result import EvalResult, Predictor


def seed_rows(env: Any, seeds: Sequence[int]) -> Any:
    """Reset ``env`` (a batched engine of ``len(seeds)`` rows) so that row ``e`` plays the episode of ``seeds[e]``;
    returns the observations ``(B, N, D)``. Seeds need not be consecutive (a row is re-seeded where they are not)."""
    obs, _ = env.reset(seed=int(seeds[0]))
    for e, s in enumerate(seeds):
        if int(s) != int(seeds[0]) + e:
            mask = np.zeros(len(seeds), dtype=bool)
            mask[e] = True
            if int(s) < e:
                raise ValueError(f"seeds[{e}]={s}: must be >= {e} (row {e} is seeded with seed + {e})")
            obs = env.reset_rows(mask, seed=int(s) - e)
    return obs


def evaluate_formation_v1(
    model: Predictor,
    preset: str,
    seeds: Sequence[int],
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    normalize_obs: Callable[[np.ndarray], np.ndarray] | None = None,
) -> EvalResult:
    """One deterministic episode per seed of ``formation_v1`` (``formation=preset``), summarised by outcome.

    Parameters
    ----------
    model : Predictor
        An SB3 model acting for one robot: ``predict(obs (M, D)) -> (actions (M, 2), state)``.
    preset : str
        The formation (a preset name or file).
    seeds : sequence of int
        One reset seed per episode (non-empty).
    env_kwargs : mapping, optional
        The other ``formation_v1.parallel_env`` arguments (the training env's).
    normalize_obs : callable, optional
        ``VecNormalize.normalize_obs`` of the training run, applied to observations ``(M, D)``.

    Returns
    -------
    EvalResult
        Mean return: the mean over episodes of the robots' mean undiscounted return.
    """
    if len(seeds) == 0:
        raise ValueError("seeds: must hold at least one seed")
    t0 = time.perf_counter()
    env = formation_v1.batched_env(len(seeds), autoreset=False, formation=preset, **dict(env_kwargs or {}))
    b, n = env.num_envs, env.num_agents
    obs = seed_rows(env, seeds)
    running = np.ones(b, dtype=bool)
    touched = np.zeros(b, dtype=bool)
    success = np.zeros(b, dtype=bool)
    returns = np.zeros(b)
    length = np.zeros(b, dtype=np.int64)
    while running.any():
        flat = np.asarray(obs, dtype=np.float32).reshape(b * n, -1)
        if normalize_obs is not None:
            flat = normalize_obs(flat)
        actions, _ = model.predict(flat, deterministic=True)
        obs, rewards, terminated, truncated, infos = env.step(np.asarray(actions).reshape(b, n, -1))
        returns[running] += rewards[running].mean(axis=1)
        length[running] += 1
        touched[running] |= infos["collision"][running].any(axis=1)
        ended = running & (terminated | truncated)
        success[ended] = infos["is_success"][ended]
        running &= ~ended
    outcomes = tuple("collision" if t else "success" if s else "timeout" for t, s in zip(touched, success))
    return EvalResult(
        episodes=b,
        success_rate=outcomes.count("success") / b,
        collision_rate=outcomes.count("collision") / b,
        stalled_rate=0.0,
        timeout_rate=outcomes.count("timeout") / b,
        mean_return=float(returns.mean()),
        mean_length=float(length.mean()),
        seeds=(int(seeds[0]), int(seeds[-1])),
        wall_time_s=time.perf_counter() - t0,
        outcomes=outcomes,
    )
