"""The ``formation_v1`` side of ``rantzer bench`` (``docs/bench.md``, "Formation suites"): the suites
``formation-random``, ``-swap``, ``-dense``, ``-trap`` and ``-passage`` (their episodes are played by
:class:`~rantzer_envs.bench.rollout.FormationV1Sim`).

An episode is drawn once from its reset seed: a shape (``scene``, whose ``start`` and ``arena`` are the
episode's), a world (``env_scene``) and, for ``task="goal"``, the goal (``env_args``); random parts come from
``formation_v1``'s own sampler. :data:`STARTS_PER_SHAPE` consecutive episodes share a shape."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.bench.episodes import EnvArgs, Episode, SuiteContext, parallel_map
from rantzer_envs.bench.rollout import formation_engine, succeeds
from rantzer_envs.bench.safe_gains import TRAP_PRESETS, _shape_key, certified_minima, paper_gain
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.envs.formation.v1.config import random_shape_arena
from rantzer_envs.scenes import formations as fp
from rantzer_envs.scenes.model import FormationSpec, NavScene

#: Second word of every suite's draws (``default_rng([seed, STREAM])``): not the env's own stream.
STREAM = 0x464F524D
#: Consecutive episodes that share one shape (each with its own start, world and goal).
STARTS_PER_SHAPE = 5
#: Team sizes, inclusive: ``formation-random``, ``-swap``, ``-dense``, ``-passage``.
RANDOM_SIZES, SWAP_SIZES, DENSE_SIZES, PASSAGE_SIZES = (4, 16), (4, 8), (4, 12), (4, 8)
#: ``formation-dense``: nearest pair of the shape, in repulsion zones ``sqrt(d + 4 r_a^2)``.
DENSE_SPACING = (1.05, 1.5)
#: ``formation-swap``: each robot's start is jittered uniformly in a disc of this radius, in units of ``L``.
SWAP_JITTER = 0.02
#: ``formation-trap``: the disc (in shortest edges) around a preset's minimum a start is drawn in.
TRAP_RADIUS = 0.05
MAX_DRAWS = 200
#: Candidate starts of a trap episode flowed together.
CANDIDATES = 8
#: ``formation-passage``: a wall of discs of this radius and centre spacing across the arena, with one gap.
WALL_RADIUS, WALL_SPACING = 0.3, 0.7
#: Surface gap of the wall: the team's width plus a margin uniform in this range (in ``L``).
GAP_MARGIN = (0.5, 1.5)
#: ``formation-passage``: obstacles of a random field, and the half-side of the arena (in ``L``).
FIELD_OBSTACLES, PASSAGE_HALF = 20, 6.0
#: Default episode counts.
EPISODES = {"random": 50, "swap": 40, "dense": 40, "trap": 12, "passage": 20}
#: The zero-shot team sizes (``formation-random16``, ``formation-random32``: not in the default run), and their
#: default episode counts. (At N = 32 the env's random starts may put more robots in one robot's repulsion zone
#: than the default ``max_sensed`` of 8 senses, which the env refuses: run the analytic policies there with
#: ``--env-arg max_sensed=16``.)
LARGE_TEAMS = {16: 50, 32: 20}


# -- drawing -----------------------------------------------------------------------------------------------------
def _world(spec: FormationSpec, arena: Any, obstacles: Sequence[tuple[float, float, float]]) -> NavScene:
    """The fixed ``formation_v1`` scene (walls ``arena``, discs ``(cx, cy, r)``) as the env reads it."""
    from rantzer_envs.envs.formation.v1.config import FormationV1Config

    arena = [list(arena[0]), list(arena[1])]
    mapping = {"arena": arena, "obstacles": [{"center": [cx, cy], "radius": r} for cx, cy, r in obstacles]}
    scene = FormationV1Config.from_kwargs(formation=spec, scene=mapping).scene
    assert scene is not None
    return scene


def _episode(
    suite: str, k: int, seed: int, spec: FormationSpec, start: FloatArray, world: Any, goal: Any, name: str = ""
) -> Episode:
    arena = world.arena if isinstance(world, NavScene) else world
    shape = dataclasses.replace(spec, start=tuple(map(tuple, start.tolist())), arena=arena, name=name or suite)
    scene = world if isinstance(world, NavScene) else _world(spec, arena, ())
    extra: EnvArgs = () if goal is None else (("goal", (float(goal[0]), float(goal[1]))), ("task", "goal"))
    return Episode(suite, k, seed, shape, env_scene=scene, env_args=extra)


def env_episode(suite: str, k: int, seed: int, spec: FormationSpec | None, **kwargs: Any) -> Episode:
    """Episode ``k`` as ``formation_v1`` draws it at ``reset(seed=seed)`` with ``kwargs`` (``spec``: the fixed
    shape; None: the shape the env drew, ``shape="random"``)."""
    eng = formation_engine(formation=spec if spec is not None else "random", **kwargs)
    eng.reset(seed=seed)
    desired = eng.desired[0]
    if spec is None:
        edges = eng.edges_of(0)
        spec = fp.from_positions("random", desired, edges)
    obstacles = [tuple(o) for o in eng.obstacles[0].tolist()]
    world = _world(spec, eng.config.arena, obstacles) if obstacles else eng.config.arena
    goal = eng.goals[0] if eng.config.task == "goal" else None
    return _episode(suite, k, seed, spec, eng.positions[0], world, goal)


def _groups(ctx: SuiteContext, name: str) -> list[tuple[int, int, np.random.Generator]]:
    """``(k, reset seed, generator of the episode's shape group)`` of every episode of suite ``name``."""
    seeds = ctx.seeds(ctx.count(EPISODES[name]))
    first = [seeds[k - k % STARTS_PER_SHAPE] for k in range(len(seeds))]
    return [(k, s, np.random.default_rng([first[k], STREAM])) for k, s in enumerate(seeds)]


def _random_shape(rng: np.random.Generator, sizes: tuple[int, int]) -> FormationSpec:
    """A random shape and graph of ``formation_v1``'s ``shape="random"`` (:func:`random_formation`)."""
    n = int(rng.integers(sizes[0], sizes[1] + 1))
    return fp.random_formation(n, int(rng.integers(0, 2**31 - 1)))


def _centred(spec: FormationSpec) -> FloatArray:
    p = np.asarray(spec.desired, dtype=np.float64)
    return p - p.mean(axis=0)


def random_suite(ctx: SuiteContext) -> tuple[Episode, ...]:
    """``formation-random``: random shapes and graphs (N from 4 to 16), the env's random starts."""
    out = []
    for k, s, rng in _groups(ctx, "random"):
        spec = _random_shape(rng, RANDOM_SIZES)
        spec = dataclasses.replace(spec, arena=random_shape_arena(spec.num_robots))  # the walls of shape="random"
        out.append(env_episode("formation-random", k, s, spec, start="random"))
    return tuple(out)


def large_team_suite(n: int) -> Callable[[SuiteContext], tuple[Episode, ...]]:
    """``formation-random{n}``: as ``formation-random`` with every shape of exactly ``n`` robots (the team sizes a
    policy trained on smaller teams meets zero-shot)."""

    def build(ctx: SuiteContext) -> tuple[Episode, ...]:
        seeds = ctx.seeds(ctx.count(LARGE_TEAMS[n]))
        out = []
        for k, s in enumerate(seeds):
            rng = np.random.default_rng([seeds[k - k % STARTS_PER_SHAPE], STREAM, n])
            spec = dataclasses.replace(_random_shape(rng, (n, n)), arena=random_shape_arena(n))
            out.append(env_episode(f"formation-random{n}", k, s, spec, start="random"))
        return tuple(out)

    return build


def _ring(n: int) -> FormationSpec:
    ang = 2 * np.pi * np.arange(n) / n + np.pi / 2
    radius = fp.SPACING / (2 * np.sin(np.pi / n))
    edges = [(k, (k + 1) % n) for k in range(n)]
    return fp.from_positions("ring", radius * np.stack([np.cos(ang), np.sin(ang)], 1), edges)


def _jitter(rng: np.random.Generator, n: int, radius: float) -> FloatArray:
    ang = rng.uniform(0.0, 2 * np.pi, n)
    rad = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    return np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)


def swap_suite(ctx: SuiteContext) -> tuple[Episode, ...]:
    """``formation-swap``: starts a permutation of the shape, jittered by :data:`SWAP_JITTER` ``L``. Odd shape groups:
    an antipodal circle (a ring of N in {4, 6, 8}, each robot on the opposite slot); even: a random shape with a
    random matching of its edges swapped (every pair must pass each other)."""
    out = []
    spec = fp.square()
    for k, s, rng in _groups(ctx, "swap"):
        group = k // STARTS_PER_SHAPE
        if k % STARTS_PER_SHAPE == 0:
            spec = _ring(int(rng.choice([4, 6, 8]))) if group % 2 else _random_shape(rng, SWAP_SIZES)
        own = np.random.default_rng([s, STREAM])
        p = _centred(spec)
        perm = np.arange(spec.num_robots)
        if group % 2:
            perm = (perm + spec.num_robots // 2) % spec.num_robots
        else:
            used: set[int] = set()
            for e in own.permutation(len(spec.edges)):
                i, j = spec.edges[int(e)]
                if i not in used and j not in used:
                    perm[[i, j]] = [j, i]
                    used |= {i, j}
        start = p[perm] + _jitter(own, spec.num_robots, SWAP_JITTER * fp.SPACING)
        assert spec.arena is not None
        out.append(_episode("formation-swap", k, s, spec, start, spec.arena, None))
    return tuple(out)


def dense_shape(spec: FormationSpec, spacing: float) -> FormationSpec:
    """``spec``'s shape and graph scaled so that its nearest pair is ``spacing`` repulsion zones apart."""
    p = np.asarray(spec.desired, dtype=np.float64)
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.where(np.eye(len(p), dtype=bool), np.inf, 0.0)
    return fp.from_positions("dense", p * (spacing * fp.ZONE_RADIUS / float(np.min(d))), list(spec.edges))


def dense_suite(ctx: SuiteContext) -> tuple[Episode, ...]:
    """``formation-dense``: random shapes (N from 4 to 12) whose nearest pair is 1.05 to 1.5 repulsion zones apart,
    the env's random starts."""
    out = []
    spec = fp.square()
    for k, s, rng in _groups(ctx, "dense"):
        if k % STARTS_PER_SHAPE == 0:
            spec = dense_shape(_random_shape(rng, DENSE_SIZES), float(rng.uniform(*DENSE_SPACING)))
        out.append(env_episode("formation-dense", k, s, spec, start="random"))
    return tuple(out)


def _wall(rng: np.random.Generator, spec: FormationSpec) -> tuple[list[tuple[float, float, float]], float]:
    """A wall of discs across the arena at ``x = 0`` with one gap (the team's width plus a margin); its centre."""
    width = float(np.ptp(_centred(spec)[:, 1])) + 2 * spec.robot_radius
    gap = width + float(rng.uniform(*GAP_MARGIN))
    y_gap = float(rng.uniform(-2.0, 2.0))
    h = PASSAGE_HALF
    ys = np.arange(-h + WALL_RADIUS, h, WALL_SPACING)
    keep = np.abs(ys - y_gap) >= 0.5 * gap + WALL_RADIUS
    return [(0.0, float(y), WALL_RADIUS) for y in ys[keep]], y_gap


def passage_suite(ctx: SuiteContext) -> tuple[Episode, ...]:
    """``formation-passage`` (``task="goal"``): a team of 4 to 8 robots to a goal, even episodes through a gap in a
    wall of discs (start in formation on one side, goal on the other), odd ones across ``formation_v1``'s random
    field of :data:`FIELD_OBSTACLES` obstacles (its random goal and start)."""
    out = []
    spec = fp.square()
    h = PASSAGE_HALF
    for k, s, rng in _groups(ctx, "passage"):
        if k % STARTS_PER_SHAPE == 0:
            spec = _random_shape(rng, PASSAGE_SIZES)
        own = np.random.default_rng([s, STREAM])
        if k % 2:
            field = {"num_obstacles": FIELD_OBSTACLES, "half_size": h}
            out.append(env_episode("formation-passage", k, s, spec, task="goal", obstacles=field))
            continue
        for _ in range(MAX_DRAWS):
            discs, y_gap = _wall(own, spec)
            goal = np.array([0.6 * h, y_gap + own.uniform(-2.0, 2.0)])
            centre = np.array([-0.6 * h, y_gap + own.uniform(-2.0, 2.0)])
            start = _centred(spec) + centre
            try:
                world = _world(spec, ((-h, -h), (h, h)), discs)
                eng = formation_engine(formation=spec, scene=world, task="goal", goal=tuple(goal))
                eng.reset(seed=s, options={"start": start})
            except ValueError:  # a slot or a start robot in a disc's zone, or outside the walls: draw again
                continue
            out.append(_episode("formation-passage", k, s, spec, start, world, goal))
            break
        else:
            raise RuntimeError(f"formation-passage, episode {k} (seed {s}): no valid gap in {MAX_DRAWS} draws")
    return tuple(out)


# -- the trap suite ---------------------------------------------------------------------
def trapped(spec: FormationSpec, k_f: float, starts: FloatArray, max_steps: int = 2000) -> NDArray[np.bool_]:
    """Which of ``starts`` ``(C, N, 2)`` lie in a spurious basin: controller (8)'s flow from it (the auditor's) does not
    reach the formation in ``max_steps`` and Newton from its end converges to a certified spurious minimum."""
    from rantzer_envs.audit.flows import formation_flow
    from rantzer_envs.audit.formation_critical import solve_critical_points
    from rantzer_envs.audit.formation_search import flow_dt
    from rantzer_envs.core.flow import FlowOutcome

    dt = flow_dt(spec, k_f)
    span = float(np.max(np.ptp(starts.reshape(-1, 2), axis=0))) + float(
        np.min(np.linalg.norm(spec.offset_array, axis=1))
    )
    flow = formation_flow(spec, k_f, starts, dt=dt, max_speed=0.1 * span * 0.05 / dt, max_steps=max_steps)
    out = np.zeros(len(starts), dtype=bool)
    for c in np.flatnonzero(flow.outcome != FlowOutcome.CONVERGED):
        out[c] = any(p.spurious_minimum for p in solve_critical_points(spec, k_f, flow.final[c : c + 1]))
    return out


def _trap_episode(args: tuple[int, int, tuple[tuple[FloatArray, ...], float], EnvArgs]) -> Episode:
    k, seed, (minima, safe), env_args = args
    spec = fp.formation_spec(TRAP_PRESETS[k % len(TRAP_PRESETS)])
    rng = np.random.default_rng([seed, STREAM])
    radius = TRAP_RADIUS * float(np.min(np.linalg.norm(spec.offset_array, axis=1)))
    k_p = paper_gain(spec)
    assert spec.arena is not None
    for _ in range(MAX_DRAWS // CANDIDATES):
        pick = rng.integers(len(minima), size=CANDIDATES)
        starts = np.stack([minima[int(i)] + _jitter(rng, spec.num_robots, radius) for i in pick])
        diff = starts[:, :, None] - starts[:, None]
        d2 = np.einsum("cijk,cijk->cij", diff, diff) + np.where(np.eye(spec.num_robots, dtype=bool), np.inf, 0.0)
        free = d2.min(axis=(1, 2)) > (2 * spec.robot_radius) ** 2
        for c in np.flatnonzero(free)[trapped(spec, k_p, starts[free])]:
            episode = _episode("formation-trap", k, seed, spec, starts[c], spec.arena, None, spec.name)
            episode = dataclasses.replace(episode, safe_gain=safe)
            if succeeds("analytic:safe", episode, env_args):  # analytic:safe escapes the trap
                return episode
    raise RuntimeError(f"formation-trap, episode {k} (seed {seed}): no certified trap in {MAX_DRAWS} draws")


def _preset_minima(name: str) -> tuple[tuple[FloatArray, ...], float]:
    minima = certified_minima(_shape_key(fp.formation_spec(name)))
    if not minima[0]:
        raise RuntimeError(f"formation-trap: the auditor finds no spurious minimum of {name!r} at the paper gain")
    return minima


def trap_suite(ctx: SuiteContext) -> tuple[Episode, ...]:
    """``formation-trap``: starts within :data:`TRAP_RADIUS` shortest edges of the certified spurious minima of
    ``trap-square`` and ``trap-random7`` at the paper gain (episodes alternate between them), each kept when
    (a) the auditor's flow from it at the paper gain stalls at a certified spurious minimum (the start lies in a
    spurious basin) and (b) ``analytic:safe`` on ``formation_v1`` reaches the formation from it. The auditor's
    search runs once per preset; the episodes are certified over ``ctx.workers`` processes."""
    seeds = ctx.seeds(ctx.count(EPISODES["trap"]))
    found = parallel_map(_preset_minima, list(TRAP_PRESETS), min(ctx.workers, len(TRAP_PRESETS)))
    args = [(k, s, found[k % len(found)], ctx.env_args) for k, s in enumerate(seeds)]
    return tuple(parallel_map(_trap_episode, args, ctx.workers))
