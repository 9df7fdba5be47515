"""Seeded episode-level evaluation of an SB3 model on RantzerNav (Gymnasium) or a formation (PettingZoo).

Episode ``e`` is reset with ``seeds[e]``, the model acts deterministically, and the outcome is read from the
last step's info: ``is_success`` and ``collision`` (for a formation, the team outcome; every agent reports the
same flags). A formation episode counts as a success only when it reached Phi without a collision.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from rantzer_envs.sb3.make import formation_env_fn, formation_preset


class Predictor(Protocol):
    """What the evaluation needs of a model: SB3's ``predict``."""

    def predict(
        self,
        observation: Any,
        state: Any = ...,
        episode_start: Any = ...,
        deterministic: bool = ...,
    ) -> Any:
        """``(actions, state)`` for a batch of observations."""


@dataclass(frozen=True)
class EvalResult:
    """Outcome rates over ``episodes`` seeded episodes.

    Attributes
    ----------
    episodes : int
    success_rate, collision_rate, timeout_rate : float
        Fractions of episodes that ended in success (without collision), in a collision, or by truncation.
    mean_return : float
        Mean undiscounted episode return (for a formation: summed over agents, divided by N).
    mean_length : float
        Mean episode length in steps.
    seeds : (int, int)
        First and last seed used.
    wall_time_s : float
    """

    episodes: int
    success_rate: float
    collision_rate: float
    timeout_rate: float
    mean_return: float
    mean_length: float
    seeds: tuple[int, int]
    wall_time_s: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        out = asdict(self)
        out["seeds"] = list(self.seeds)
        return out


def _summarise(outcomes: list[tuple[bool, bool, float, int]], seeds: Sequence[int], t0: float) -> EvalResult:
    n = len(outcomes)
    success = sum(1 for s, c, _, _ in outcomes if s and not c)
    collision = sum(1 for _, c, _, _ in outcomes if c)
    return EvalResult(
        episodes=n,
        success_rate=success / n,
        collision_rate=collision / n,
        timeout_rate=(n - success - collision) / n,
        mean_return=float(np.mean([r for _, _, r, _ in outcomes])),
        mean_length=float(np.mean([length for _, _, _, length in outcomes])),
        seeds=(int(seeds[0]), int(seeds[-1])),
        wall_time_s=time.perf_counter() - t0,
    )


def evaluate_episodes(
    model: Predictor,
    env_id: str,
    seeds: Sequence[int],
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    normalize_obs: Callable[[np.ndarray], np.ndarray] | None = None,
) -> EvalResult:
    """Run one deterministic episode per seed and summarise the outcomes.

    Parameters
    ----------
    model : Predictor
        An SB3 model (``predict(obs (B, obs_dim)) -> (actions (B, act_dim), state)``).
    env_id : str
        Gymnasium id or ``formation:PRESET``.
    seeds : sequence of int
        One reset seed per episode (non-empty); evaluations use the evaluation stream
        (:func:`rantzer_envs.seeding.evaluation_seeds`).
    env_kwargs : mapping, optional
        Env constructor keywords (e.g. ``scene="gap-trap"``).
    normalize_obs : callable, optional
        ``VecNormalize.normalize_obs`` of the training run, applied to observations ``(B, obs_dim)``.
    """
    if len(seeds) == 0:
        raise ValueError("seeds: must hold at least one seed")
    norm = normalize_obs if normalize_obs is not None else (lambda x: x)
    t0 = time.perf_counter()
    preset = formation_preset(env_id)
    kwargs = dict(env_kwargs or {})
    outcomes: list[tuple[bool, bool, float, int]] = []
    if preset is not None:
        penv = formation_env_fn(preset, kwargs)()
        try:
            for seed in seeds:
                outcomes.append(_formation_episode(model, penv, int(seed), norm))
        finally:
            penv.close()
        return _summarise(outcomes, seeds, t0)
    env = gym.make(env_id, **kwargs)
    try:
        for seed in seeds:
            obs, _ = env.reset(seed=int(seed))
            total, steps = 0.0, 0
            while True:
                action, _ = model.predict(norm(obs[None, :]), deterministic=True)
                obs, reward, terminated, truncated, info = env.step(np.asarray(action)[0])
                total += float(reward)
                steps += 1
                if terminated or truncated:
                    break
            outcomes.append((_flag(info, "is_success"), _flag(info, "collision"), total, steps))
    finally:
        env.close()
    return _summarise(outcomes, seeds, t0)


def _formation_episode(
    model: Predictor, penv: Any, seed: int, norm: Callable[[np.ndarray], np.ndarray]
) -> tuple[bool, bool, float, int]:
    obs, _ = penv.reset(seed=seed)
    agents = list(penv.possible_agents)
    total, steps = 0.0, 0
    while True:
        batch = np.stack([obs[a] for a in agents])
        actions, _ = model.predict(norm(batch), deterministic=True)
        action_dict = {a: np.asarray(actions)[j] for j, a in enumerate(agents)}
        obs, rewards, terms, truncs, infos = penv.step(action_dict)
        total += float(np.mean([rewards[a] for a in agents]))
        steps += 1
        if all(terms[a] or truncs[a] for a in agents):
            break
        if any(terms[a] or truncs[a] for a in agents):
            raise RuntimeError("formation env: agents ended their episode at different steps")
    info = infos[agents[0]]
    return _flag(info, "is_success"), _flag(info, "collision"), total, steps


def _flag(info: Mapping[str, Any], key: str) -> bool:
    return bool(info.get(key, False))
