"""Policies of a :class:`~rantzer_envs.bench.specs.PolicySpec` as actors: observations in, actions out.

An actor serves ``B`` episodes stepped together (rows of a batched env, or the agents of one formation
episode): ``actor(obs (B, D)) -> actions (B, 2)``. Everything an actor draws at random comes from
generators seeded by the episode's seed, so actions never depend on how episodes are batched.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from rantzer_envs.bench.episodes import Episode
from rantzer_envs.bench.safe_gains import paper_bound
from rantzer_envs.bench.specs import PolicySpec, load_policy
from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import FormationSpec, NavScene

Actor = Callable[[np.ndarray], FloatArray]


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


def nav_gain(spec: PolicySpec, episode: Episode) -> float:
    """``k_a`` of an analytic spec on an episode's scene: :func:`rantzer_envs.policies.gains.scene_gain` with the
    safe gain the bench has cached (``episode.safe_gain``) and ``M m1`` memoised per process
    (:func:`~rantzer_envs.bench.safe_gains.paper_bound`: ~20 ms for 8 obstacles, seconds for the forest)."""
    from rantzer_envs.policies.gains import scene_gain

    scene = episode.scene
    assert isinstance(scene, NavScene) and spec.gain is not None
    factor = PAPER_GAIN_FACTOR if spec.factor is None else spec.factor
    bound = paper_bound(scene) if isinstance(spec.gain, str) else None
    return scene_gain(scene.with_start(None), spec.gain, factor, safe=episode.safe_gain, bound=bound)


class _AnalyticNavActor:
    """``AnalyticNavPolicy`` for a batch of episodes, one gain per row (one ``predict`` per step)."""

    def __init__(self, spec: PolicySpec, episodes: Sequence[Episode], layout: Any, config: Any) -> None:
        from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy

        scenes = [e.scene for e in episodes]
        profile = scenes[0].repulsion
        if any(s.repulsion != profile for s in scenes):
            raise ValueError("analytic batch: every scene of a batch must share its repulsion profile")
        if any(s.robot_radius != scenes[0].robot_radius for s in scenes):
            raise ValueError("analytic batch: every scene of a batch must share its robot radius")
        k_a = np.array([nav_gain(spec, e) for e in episodes], dtype=np.float64)
        self.policy = AnalyticNavPolicy(
            layout,
            profile,
            k_a if len(episodes) > 1 else float(k_a[0]),
            float(config.v_max),
            dt=float(config.dt),
            integrator=spec.integrator,  # type: ignore[arg-type]
            speed=spec.speed,  # type: ignore[arg-type]
            robot_radius=scenes[0].robot_radius,
        )
        self.single = len(episodes) == 1

    def __call__(self, obs: np.ndarray) -> FloatArray:
        if self.single:  # one env stepped alone: the policy's single-observation call
            return np.asarray(self.policy.predict(obs[0])[0], dtype=np.float64)[None]
        return np.asarray(self.policy.predict(obs)[0], dtype=np.float64)


def _analytic_formation_actor(spec: PolicySpec, episode: Episode, env: Any) -> Actor:
    """Controller (8) on ``formation_v0`` at the ``k_f`` of :func:`~rantzer_envs.bench.formation.formation_k_f`;
    ``formation_v1``'s analytic policy on its engine (:func:`~rantzer_envs.bench.formation.analytic_v1_policy`)."""
    from rantzer_envs.bench.formation import analytic_v1_policy, formation_k_f
    from rantzer_envs.envs.formation.v1.engine import FormationBatch
    from rantzer_envs.policies.analytic_formation import AnalyticFormationPolicy

    base = getattr(env, "unwrapped", env)
    if isinstance(base, FormationBatch):
        v1 = analytic_v1_policy(spec, episode, base)
        return lambda obs: np.asarray(v1(obs), dtype=np.float64)
    assert spec.gain is not None
    policy = AnalyticFormationPolicy.from_env(
        base, gain=formation_k_f(base.config.spec, spec.gain, spec.factor, episode.safe_gain)
    )

    def act(obs: np.ndarray) -> FloatArray:
        return np.asarray(policy.predict(obs, deterministic=True)[0], dtype=np.float64)

    return act


def make_actor(
    spec: PolicySpec,
    episodes: Sequence[Episode],
    *,
    rows: int | None = None,
    env: Any = None,
    batched: bool = True,
    model: Any = None,
) -> Actor:
    """An actor for ``episodes`` stepped together (nav: a row each; formation: one episode, a row per agent).

    Parameters
    ----------
    spec : PolicySpec
    episodes : sequence of Episode
        The episodes of the batch; a formation batch is one episode.
    rows : int, optional
        Rows of the observation batch (default ``len(episodes)``; the number of agents for a formation).
    env : env, optional
        The env the batch runs in (the analytic policies read its observation layout and ``v_max``).
    batched : bool
        False: one navigation episode stepped alone (the analytic policy's own ``predict`` is used).
    model : object, optional
        The ``sb3`` or ``module`` policy's object, already loaded (loaded from the spec when None).
    """
    n = len(episodes) if rows is None else rows
    if spec.kind == "zero":
        return _zero_actor
    if spec.kind == "random":
        first = episodes[0].seed * 10_000
        seeds = [e.seed for e in episodes] if rows is None else [first + k for k in range(n)]
        return _RandomActor(seeds)
    if spec.kind in ("sb3", "module"):
        obj = model if model is not None else load_policy(spec)
        return _PredictActor(obj, n, batched=spec.takes_batches(obj))
    if isinstance(episodes[0].scene, FormationSpec):
        return _analytic_formation_actor(spec, episodes[0], env)
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    return _AnalyticNavActor(spec, episodes if batched else episodes[:1], base.layout, base.config)
