"""Policies of a :class:`~rantzer_envs.bench.specs.PolicySpec` as actors: batch of observations in, actions out.

An actor serves ``B`` episodes stepped together (rows of a batched env, or the agents of one formation
episode): ``actor(obs (B, D)) -> actions (B, 2)``. Everything an actor draws at random comes from
generators seeded by the episode's seed, so actions never depend on how episodes are batched.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from rantzer_envs.bench.specs import PolicySpec, load_sb3, load_user_policy
from rantzer_envs.bench.suites import Episode
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import FormationSpec, NavScene

Actor = Callable[[np.ndarray], FloatArray]
#: Margin of the ``analytic:safe`` gain above the auditor's safe gain.
SAFE_MARGIN = 0.1


@functools.lru_cache(maxsize=8)
def _sb3_model(spec: PolicySpec) -> Any:
    return load_sb3(spec)


@functools.lru_cache(maxsize=8)
def _user_object(spec: PolicySpec) -> Any:
    return load_user_policy(spec)


def user_policy_batched(spec: PolicySpec) -> bool:
    """Whether a user's policy declares ``batched = True`` (it then gets whole batches of observations)."""
    return bool(getattr(_user_object(spec), "batched", False))


def _predict(obj: Any, obs: np.ndarray, state: Any, episode_start: np.ndarray) -> tuple[np.ndarray, Any]:
    out = obj.predict(obs, state=state, episode_start=episode_start, deterministic=True)
    if isinstance(out, tuple) and len(out) == 2:
        return np.asarray(out[0], dtype=np.float64), out[1]
    return np.asarray(out, dtype=np.float64), None


class _PredictActor:
    """An SB3-style ``predict`` object; one call per step for the batch (or per row when not batched)."""

    def __init__(self, obj: Any, rows: int, batched: bool) -> None:
        self.obj = obj
        self.rows = rows
        self.batched = batched
        self.state: Any = None if batched else [None] * rows
        self.first = True

    def __call__(self, obs: np.ndarray) -> FloatArray:
        start = np.full(self.rows, self.first)
        self.first = False
        if self.batched:
            act, self.state = _predict(self.obj, obs, self.state, start)
            return act.reshape(self.rows, -1)
        out = []
        for b in range(self.rows):
            act, self.state[b] = _predict(self.obj, obs[b], self.state[b], start[b : b + 1])
            out.append(act.reshape(-1))
        return np.stack(out)


class _RandomActor:
    """Uniform actions in ``[-1, 1]^2``, row ``b`` from a generator seeded by its episode seed."""

    def __init__(self, seeds: Sequence[int]) -> None:
        self.rngs = [np.random.default_rng([int(s), 0x52414E44]) for s in seeds]

    def __call__(self, obs: np.ndarray) -> FloatArray:
        return np.stack([rng.uniform(-1.0, 1.0, 2) for rng in self.rngs])


def _zero_actor(obs: np.ndarray) -> FloatArray:
    return np.zeros((obs.shape[0], 2))


def nav_gain(spec: PolicySpec, scene: NavScene) -> float | str:
    """The gain argument of ``AnalyticNavPolicy.for_scene`` for a spec on a scene (the safe gain computed)."""
    if spec.gain == "safe":
        return _cached_safe_gain(scene.with_start(None), SAFE_MARGIN)
    assert spec.gain is not None
    return spec.gain


@functools.lru_cache(maxsize=4096)
def _cached_safe_gain(scene: NavScene, margin: float) -> float:
    from rantzer_envs.audit import safe_policy_gain

    return float(safe_policy_gain(scene, margin))


def _analytic_nav_actor(spec: PolicySpec, scenes: Sequence[NavScene]) -> Actor:
    from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy

    policies = [AnalyticNavPolicy.for_scene(s, gain=nav_gain(spec, s), factor=spec.factor) for s in scenes]

    def act(obs: np.ndarray) -> FloatArray:
        return np.stack([p.predict(obs[b], deterministic=True)[0] for b, p in enumerate(policies)])

    return act


def _analytic_formation_actor(spec: PolicySpec, env: Any) -> Actor:
    from rantzer_envs.policies.analytic_formation import PAPER_GAIN_FACTOR, AnalyticFormationPolicy

    factor = PAPER_GAIN_FACTOR if spec.factor is None else spec.factor
    policy = AnalyticFormationPolicy.from_env(env, gain=spec.gain, factor=factor)  # type: ignore[arg-type]

    def act(obs: np.ndarray) -> FloatArray:
        return np.asarray(policy.predict(obs, deterministic=True)[0], dtype=np.float64)

    return act


def make_actor(spec: PolicySpec, episodes: Sequence[Episode], *, rows: int | None = None, env: Any = None) -> Actor:
    """An actor for ``episodes`` stepped together (nav: one row each; formation: one episode, a row per agent).

    Parameters
    ----------
    spec : PolicySpec
    episodes : sequence of Episode
        The episodes of the batch; a formation batch is one episode.
    rows : int, optional
        Rows of the observation batch (default ``len(episodes)``; the number of agents for a formation).
    env : FormationEnv, optional
        The formation env (the analytic formation policy reads its layout and config).
    """
    n = len(episodes) if rows is None else rows
    if spec.kind == "zero":
        return _zero_actor
    if spec.kind == "random":
        seeds = [e.seed for e in episodes] if rows is None else [episodes[0].seed * 10_000 + k for k in range(n)]
        return _RandomActor(seeds)
    if spec.kind == "sb3":
        return _PredictActor(_sb3_model(spec), n, batched=True)
    if spec.kind == "module":
        obj = _user_object(spec)
        return _PredictActor(obj, n, batched=bool(getattr(obj, "batched", False)))
    if isinstance(episodes[0].scene, FormationSpec):
        return _analytic_formation_actor(spec, env)
    return _analytic_nav_actor(spec, [e.scene for e in episodes])  # type: ignore[misc]
