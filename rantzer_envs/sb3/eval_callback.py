"""The periodic evaluation of a training run: every ``eval_freq`` env steps, :func:`evaluate_episodes` (the
benchmark's runner, outcomes and stall rule) on a fixed list of seeds, recorded for the run's metadata."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from rantzer_envs.sb3.evaluation import evaluate_episodes


class BenchEvalCallback(BaseCallback):
    """Evaluate the model being trained every ``eval_freq`` calls of the training env's ``step``.

    Parameters
    ----------
    env_id : str
        The training env's id (``RantzerNav-v1``, ``formation:square``, ...).
    seeds : sequence of int
        The reset seeds of every evaluation (the same episodes each time).
    eval_freq : int
        Calls of the (vectorised) env's step between two evaluations (``>= 1``).
    env_kwargs : mapping, optional
        The training env's keyword arguments.
    normalize_obs : callable, optional
        Returns the current observation normaliser (e.g. ``lambda: train_env.normalize_obs``), or None; called
        at each evaluation, so the running statistics of the moment are used.

    Attributes
    ----------
    history : list of dict
        One record per evaluation: ``timesteps``, ``mean_reward`` (the mean episode return), the four
        outcome rates (``success_rate``, ``collision_rate``, ``stalled_rate``, ``timeout_rate``) and
        ``mean_length``.
    """

    def __init__(
        self,
        env_id: str,
        seeds: Sequence[int],
        eval_freq: int,
        *,
        env_kwargs: Mapping[str, Any] | None = None,
        normalize_obs: Callable[[], Callable[[np.ndarray], np.ndarray] | None] | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose=verbose)
        if eval_freq < 1:
            raise ValueError(f"eval_freq={eval_freq!r}: must be >= 1")
        if len(seeds) == 0:
            raise ValueError("seeds: must hold at least one seed")
        self.env_id = env_id
        self.seeds = [int(s) for s in seeds]
        self.eval_freq = int(eval_freq)
        self.env_kwargs = dict(env_kwargs or {})
        self.normalize_obs = normalize_obs
        self.history: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        if self.n_calls % self.eval_freq == 0:
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, Any]:
        """Evaluate the model now and append the record to :attr:`history`."""
        norm = self.normalize_obs() if self.normalize_obs is not None else None
        res = evaluate_episodes(self.model, self.env_id, self.seeds, env_kwargs=self.env_kwargs, normalize_obs=norm)
        record = {
            "timesteps": int(self.num_timesteps),
            "mean_reward": res.mean_return,
            "success_rate": res.success_rate,
            "collision_rate": res.collision_rate,
            "stalled_rate": res.stalled_rate,
            "timeout_rate": res.timeout_rate,
            "mean_length": res.mean_length,
        }
        self.history.append(record)
        if self.verbose:
            print(f"eval at {record['timesteps']} steps: success {res.success_rate:.1%} over {res.episodes} episodes")
        return record


class WallTimeLimit(BaseCallback):
    """Stop training once ``limit_s`` seconds of wall time have passed since ``start`` (a ``time.perf_counter``).

    Checked at each (vectorised) env step, so a run stops within one step of the limit; the run's metadata
    then records fewer steps than asked for.
    """

    def __init__(self, start: float, limit_s: float) -> None:
        super().__init__(verbose=0)
        if not (limit_s > 0 and np.isfinite(limit_s)):
            raise ValueError(f"limit_s={limit_s!r}: must be a finite number of seconds > 0")
        self.start = float(start)
        self.limit_s = float(limit_s)

    def _on_step(self) -> bool:
        return time.perf_counter() - self.start < self.limit_s
