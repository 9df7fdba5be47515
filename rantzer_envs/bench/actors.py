"""Policies as actors: ``actor(obs (B, D)) -> actions (B, 2)`` for ``B`` episodes stepped together (rows of
a batched env, or the agents of a formation episode). Random draws come from generators seeded by the
episode's seed, so actions never depend on the batching."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.bench.episodes import Episode
from rantzer_envs.bench.safe_gains import _compute, formation_k_f, paper_bound, scene_key, stiffness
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


def _gain(spec: PolicySpec, scene: NavScene, safe: float | None) -> float:
    """:func:`rantzer_envs.policies.gains.scene_gain` of a spec on a scene without its start, given its safe gain
    and with ``M m1`` memoised per process (:func:`~rantzer_envs.bench.safe_gains.paper_bound`)."""
    from rantzer_envs.policies.gains import scene_gain

    assert spec.gain is not None
    factor = PAPER_GAIN_FACTOR if spec.factor is None else spec.factor
    bound = paper_bound(scene) if isinstance(spec.gain, str) else None
    return scene_gain(scene, spec.gain, factor, safe=safe, bound=bound)


def nav_gain(spec: PolicySpec, episode: Episode) -> float:
    """``k_a`` of an analytic spec on an episode's scene (with the safe gain the bench has cached)."""
    assert isinstance(episode.scene, NavScene)
    return _gain(spec, episode.scene.with_start(None), episode.safe_gain)


def _profile(episodes: Sequence[Episode]) -> Any:
    """The repulsion profile every scene of a batch shares (``ValueError`` otherwise)."""
    profile = episodes[0].scene.repulsion
    if any(e.scene.repulsion != profile for e in episodes):
        raise ValueError("analytic batch: every scene of a batch must share its repulsion profile")
    return profile


class _AnalyticNavActor:
    """``AnalyticNavPolicy`` for a batch of episodes, one gain per row (one ``predict`` per step)."""

    def __init__(self, spec: PolicySpec, episodes: Sequence[Episode], layout: Any, config: Any) -> None:
        from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy

        scenes = [e.scene for e in episodes]
        profile = _profile(episodes)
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


@functools.lru_cache(maxsize=1024)
def _inflated_safe_gain(key: str, scene: NavScene) -> float:
    """The auditor's safe gain of an inflated scene (``key``: its fingerprint), once per process."""
    return _compute(scene)


#: The share of the largest offset a scene allows (:func:`~rantzer_envs.scenes.offset.max_offset`) that caps the
#: offset-point policy's offset in that scene.
OFFSET_CAP = 0.5
#: The share of a scene's narrowest gap (:func:`narrowest_gap`) that caps the offset-point policy's default offset
#: in that scene: the inflation narrows every gap by ``2 l``, so it keeps at least half of each.
OFFSET_GAP_SHARE = 0.25


@functools.lru_cache(maxsize=256)
def narrowest_gap(scene: NavScene) -> float:
    """The smallest positive surface gap between two obstacles whose repulsion zones overlap (the inflated radii,
    so the gap the robot's centre has), ``inf`` when there is none: where a gap trap can be (docs/theory.md,
    "What is true"), and what the offset point's inflation narrows by ``2 l``."""
    from rantzer_envs.audit.geometry import overlapping_pairs

    pairs = np.asarray(overlapping_pairs(scene), dtype=np.intp).reshape(-1, 2)
    c, r = scene.centers, scene.inflated_radii
    gaps = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1) - r[pairs[:, 0]] - r[pairs[:, 1]]
    gaps = gaps[gaps > 0.0]
    return float(np.min(gaps)) if gaps.size else math.inf


def episode_offset(spec: PolicySpec, episode: Episode) -> float:
    """The offset ``l`` of an ``offset-point`` spec in an episode's scene: the spec's, capped at
    :data:`OFFSET_CAP` of the largest the scene allows (a goal near an obstacle's zone allows only a small one);
    the default offset (no ``:l=L``) is also capped at :data:`OFFSET_GAP_SHARE` of the scene's narrowest gap. An
    inflation that nearly closes a gap leaves a spurious minimum in it up to gains far above the auditor's safe gain
    of the inflated scene (docs/theory.md, "Robots that cannot move sideways")."""
    from rantzer_envs.scenes.offset import max_offset

    scene = episode.scene
    assert isinstance(scene, NavScene)
    cap = OFFSET_CAP * max_offset(scene)
    if not spec.offset_given:
        cap = min(cap, OFFSET_GAP_SHARE * narrowest_gap(scene.with_start(None)))
    return min(spec.offset, cap)


def unicycle_gain(spec: PolicySpec, episode: Episode, offset: float | None = None) -> float:
    """``k_a`` of an ``offset-point`` spec (on the episode's scene inflated by the offset ``l``, where the
    navigation guarantee holds for the offset point) or of ``gradient-tracking`` (on the scene itself)."""
    if spec.kind != "offset-point":
        return nav_gain(spec, episode)
    from rantzer_envs.scenes.offset import offset_scene

    assert isinstance(episode.scene, NavScene)
    inflated = offset_scene(episode.scene.with_start(None), episode_offset(spec, episode) if offset is None else offset)
    return _gain(spec, inflated, _inflated_safe_gain(scene_key(inflated), inflated) if spec.gain == "safe" else None)


class _UnicycleNavActor:
    """``OffsetPointPolicy`` or ``GradientTrackingPolicy`` for a batch of episodes of a unicycle (or a
    differential drive, whose wheel speeds are mapped from the ``(v, omega)`` they command), one gain per row
    (the offset-point policy: one policy per distinct offset of the rows' scenes, :func:`episode_offset`)."""

    def __init__(self, spec: PolicySpec, episodes: Sequence[Episode], layout: Any, config: Any) -> None:
        from rantzer_envs.policies.unicycle_nav import GradientTrackingPolicy, OffsetPointPolicy

        profile = _profile(episodes)
        kin = config.robot_kinematics
        self.kin = kin
        self.rows = len(episodes)
        offsets = [episode_offset(spec, e) if spec.kind == "offset-point" else 0.0 for e in episodes]
        self.groups: list[tuple[NDArray[np.intp], Any]] = []
        for offset in sorted(set(offsets)):
            rows = np.flatnonzero(np.array(offsets) == offset)
            k_a = np.array([unicycle_gain(spec, episodes[i], offset) for i in rows.tolist()], dtype=np.float64)
            policy: Any
            if spec.kind == "offset-point":
                policy = OffsetPointPolicy(
                    layout,
                    profile,
                    k_a,
                    offset,
                    kin.v_max,
                    kin.omega_max,
                    speed=spec.speed,  # type: ignore[arg-type]
                    dt=float(config.dt),
                    integrator=spec.integrator,  # type: ignore[arg-type]
                )
            else:
                policy = GradientTrackingPolicy(
                    layout, profile, k_a, kin.v_max, kin.omega_max, k=spec.track, forward_only=kin.forward_only
                )
            self.groups.append((rows, policy))

    def __call__(self, obs: np.ndarray) -> FloatArray:
        act = np.zeros((self.rows, 2))
        for rows, policy in self.groups:
            act[rows] = np.asarray(policy.predict(obs[rows])[0], dtype=np.float64).reshape(-1, 2)
        if self.kin.kind == "diff_drive":  # the wheel speeds of (v, omega): v_r, l = v +- omega b / 2
            v = act[:, 0] * self.kin.v_max
            half = 0.5 * act[:, 1] * self.kin.omega_max * self.kin.wheel_base
            act = np.clip(np.stack([v - half, v + half], axis=1) / self.kin.v_max, -1.0, 1.0)
        return act


def analytic_v1_policy(spec: Any, episode: Episode, engine: Any) -> Any:
    """``formation_v1``'s analytic policy of an ``analytic:`` spec on an episode: ``k_f`` of :func:`formation_k_f`,
    and its attraction cap (4 ``v_max`` at the paper gain, the attraction the env's default ``dt`` is designed for)
    raised with :func:`~rantzer_envs.bench.safe_gains.stiffness` (the engine's ``dt`` is lowered with it,
    :class:`~rantzer_envs.bench.rollout.FormationV1Sim`)."""
    from rantzer_envs.policies.analytic_formation import ATTRACTION_CAP, AnalyticFormationV1Policy

    shape = engine.config.spec
    k_f = formation_k_f(shape, spec.gain, spec.factor, episode.safe_gain)
    cap = ATTRACTION_CAP * stiffness(shape, k_f)
    return AnalyticFormationV1Policy.from_env(engine, gain=k_f, attraction_cap=cap)


def _analytic_formation_actor(spec: PolicySpec, episode: Episode, env: Any) -> Actor:
    """Controller (8) on ``formation_v0`` at the ``k_f`` of :func:`~rantzer_envs.bench.formation.formation_k_f`;
    ``formation_v1``'s analytic policy on its engine (:func:`~rantzer_envs.bench.formation.analytic_v1_policy`)."""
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
    """An actor for ``episodes`` stepped together (navigation: a row each; formation: one episode with
    ``rows`` agents) in ``env`` (the analytic policies read its layout and config). ``batched=False``: one
    navigation episode alone (the policy's single-observation ``predict``); ``model``: the ``sb3``/``module``
    object already loaded."""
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
    if spec.kind in ("offset-point", "gradient-tracking"):
        return _UnicycleNavActor(spec, episodes if batched else episodes[:1], base.layout, base.config)
    return _AnalyticNavActor(spec, episodes if batched else episodes[:1], base.layout, base.config)
