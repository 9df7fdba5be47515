"""Scenario suites of ``rantzer bench``: named, seeded episode lists that every policy runs identically (a paired
design), in the registry :data:`SUITES` keyed by ``(env, name)``; a new suite is one :class:`SuiteDef` entry
there (a builder from a :class:`SuiteContext` to episodes). What each suite holds and how it is drawn is
``docs/bench.md``, "Suites" and "How the suites are generated"; episode ``k`` is reset with
``evaluation_seed(S, k)`` (``--seed S``), and random scenes and starts come from :meth:`SuiteContext.env_draw`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rantzer_envs.bench import formation as fb
from rantzer_envs.bench.episodes import DEFAULT_RANDOM_EPISODES, EnvArgs, EnvKind, Episode, SuiteContext
from rantzer_envs.bench.rollout import FORMATION_MAX_STEPS
from rantzer_envs.bench.trap import TRAP_EPISODES, trap_suite
from rantzer_envs.scenes import NAV_PRESETS, load_nav_scene
from rantzer_envs.scenes.model import FormationSpec, NavScene, Point
from rantzer_envs.seeding import evaluation_seed

PAPER_SCENES = ("paper-fig1", "paper-fig1-narrow", "gap-trap")
DENSE_EPISODES = 100
#: ``dense``: obstacles per scene and the probability that one is placed in a narrow pair.
DENSE_OBSTACLES = 16
DENSE_NARROW_GAP_PROB = 0.6
FOREST_EPISODES = 20
#: ``forest``: goal and start at least this far apart, and the step budget of its episodes (a path of 300).
FOREST_MIN_DISTANCE = 40.0
FOREST_MAX_STEPS = 3000
#: ``forest``: episodes that share a goal; second words of the goal and start seeds; draws of a start.
STARTS_PER_GOAL = 5
GOAL_STREAM = 0x474F414C
START_STREAM = 0x53545254
MAX_DRAWS = 1000
#: Name of the suite of ``--scene`` files.
FILES_SUITE = "files"

Builder = Callable[[SuiteContext], tuple[Episode, ...]]


@dataclass(frozen=True)
class SuiteDef:
    """A registered suite: ``build(context) -> episodes``. ``sampled``: episodes drawn from a distribution
    (only ``--plot-episodes`` of them plotted, ten listed in ``results.json``, one sweep curve for the suite);
    ``default``: run without ``--suite``; ``episodes``, ``max_steps``: its own count and step budget (None: fixed
    suite, the env's budget); ``env_versions``: the versions that take its scenes (a policy on another skips it)."""

    name: str
    env: EnvKind
    build: Builder
    sampled: bool = False
    default: bool = False
    episodes: int | None = None
    max_steps: int | None = None
    env_versions: tuple[int, ...] = (0, 1)


def _paper(ctx: SuiteContext) -> tuple[Episode, ...]:
    scenes = [NAV_PRESETS[name]() for name in PAPER_SCENES]
    return tuple(Episode("paper", k, evaluation_seed(ctx.seed, k), s, env_scene=s) for k, s in enumerate(scenes))


def _random(ctx: SuiteContext) -> tuple[Episode, ...]:
    return random_episodes(ctx.seeds(), ctx=ctx)


def dense_env_args(env_args: EnvArgs = ()) -> EnvArgs:
    """The ``dense`` suite's env arguments: the run's ``random_scenes`` (default: the ``random`` suite's
    sizes) with :data:`DENSE_OBSTACLES` obstacles and narrow-pair probability :data:`DENSE_NARROW_GAP_PROB`."""
    from rantzer_envs.envs.nav.config import RandomScenes

    base = RandomScenes.coerce(dict(env_args).get("random_scenes", RandomScenes()))
    spec = dataclasses.replace(base, num_obstacles=DENSE_OBSTACLES, narrow_gap_prob=DENSE_NARROW_GAP_PROB)
    return (("random_scenes", spec),)


def _dense(ctx: SuiteContext) -> tuple[Episode, ...]:
    extra = dense_env_args(ctx.env_args)
    seeds = ctx.seeds(ctx.count(DENSE_EPISODES))
    return tuple(Episode("dense", k, s, ctx.env_draw(s, extra=extra), env_args=extra) for k, s in enumerate(seeds))


def _forest_points(base: NavScene) -> Callable[[np.random.Generator], Point]:
    """``draw(rng)``: the env's next random start of ``base`` from ``rng``."""
    from rantzer_envs.scenes.sampling import draw_free_points, scene_free_space

    assert base.arena is not None
    space = scene_free_space(base, base.arena)

    def draw(rng: np.random.Generator) -> Point:
        p = draw_free_points([rng], space, f"scene {base.name!r}")[0].tolist()
        return (p[0], p[1])

    return draw


def forest_goal(seed: int) -> Point:
    """The ``forest`` goal of the group whose first episode has reset seed ``seed``."""
    from rantzer_envs.scenes.presets import forest

    return _forest_points(forest())(np.random.default_rng([seed, GOAL_STREAM]))


def forest_start(seed: int, goal: Point) -> Point:
    """The ``forest`` start of reset seed ``seed``: at least :data:`FOREST_MIN_DISTANCE` from ``goal``."""
    from rantzer_envs.scenes.presets import forest

    rng = np.random.default_rng([seed, START_STREAM])
    draw = _forest_points(forest())
    for _ in range(MAX_DRAWS):
        p = draw(rng)
        if math.hypot(p[0] - goal[0], p[1] - goal[1]) >= FOREST_MIN_DISTANCE:
            return p
    raise RuntimeError(f"forest suite: no start {FOREST_MIN_DISTANCE} from goal {goal} in {MAX_DRAWS} draws")


def _forest(ctx: SuiteContext) -> tuple[Episode, ...]:
    from rantzer_envs.scenes.presets import forest

    base = forest()
    out = []
    scene = base
    for k, s in enumerate(ctx.seeds(ctx.count(FOREST_EPISODES))):
        if k % STARTS_PER_GOAL == 0:
            scene = dataclasses.replace(base, goal=forest_goal(s), start=None, name="forest")
        episode_scene = scene.with_start(forest_start(s, scene.goal))
        out.append(Episode("forest", k, s, episode_scene, env_scene=episode_scene))
    return tuple(out)


def _formation_spec(ctx: SuiteContext) -> FormationSpec:
    from rantzer_envs.scenes.formations import formation_spec

    return formation_spec("square") if ctx.formation is None else ctx.formation


def _formation_preset(ctx: SuiteContext) -> tuple[Episode, ...]:
    spec = _formation_spec(ctx)
    if spec.start is None:
        raise ValueError(f"--suite preset: formation {spec.name!r} has no start; use --suite random")
    return (Episode(suite="preset", episode=0, seed=evaluation_seed(ctx.seed), scene=spec),)


def _formation_random(ctx: SuiteContext) -> tuple[Episode, ...]:
    return random_episodes(ctx.seeds(), formation=_formation_spec(ctx))


#: Every suite, keyed by ``(env, name)``, in the order ``--suite`` lists them.
SUITES: dict[tuple[EnvKind, str], SuiteDef] = {
    (s.env, s.name): s
    for s in (
        SuiteDef("paper", "nav", _paper, default=True),
        SuiteDef("random", "nav", _random, sampled=True, default=True, episodes=DEFAULT_RANDOM_EPISODES),
        SuiteDef("trap", "nav", trap_suite, sampled=True, default=True, episodes=TRAP_EPISODES),
        SuiteDef("dense", "nav", _dense, sampled=True, episodes=DENSE_EPISODES, env_versions=(1,)),
        SuiteDef(
            "forest",
            "nav",
            _forest,
            sampled=True,
            episodes=FOREST_EPISODES,
            max_steps=FOREST_MAX_STEPS,
            env_versions=(1,),
        ),
        SuiteDef(
            "preset", "formation", _formation_preset, default=True, max_steps=FORMATION_MAX_STEPS, env_versions=(0,)
        ),
        SuiteDef(
            "random",
            "formation",
            _formation_random,
            sampled=True,
            default=True,
            episodes=DEFAULT_RANDOM_EPISODES,
            max_steps=FORMATION_MAX_STEPS,
            env_versions=(0,),
        ),
        *(
            SuiteDef(
                f"formation-{name}", "formation", build, sampled=True, default=True, episodes=count, env_versions=(1,)
            )
            for name, build, count in (
                (name, getattr(fb, f"{name}_suite"), count) for name, count in fb.EPISODES.items()
            )
        ),
        *(
            SuiteDef(
                f"formation-random{n}",
                "formation",
                fb.large_team_suite(n),
                sampled=True,
                episodes=count,
                env_versions=(1,),
            )
            for n, count in fb.LARGE_TEAMS.items()
        ),
    )
}


def suite_names(env: EnvKind | None = None) -> tuple[str, ...]:
    """The registered suite names (of one env, or of all), in registry order."""
    return tuple(dict.fromkeys(name for e, name in SUITES if env is None or e == env))


#: The suite of ``--scene`` files (not registered: built from the files, see :func:`file_suite`).
FILES_DEF = SuiteDef(FILES_SUITE, "nav", lambda ctx: ())


def suite_def(env: EnvKind, name: str) -> SuiteDef:
    """The registered suite ``name`` of ``env``; ``ValueError`` naming the suites of that env otherwise."""
    if (env, name) in SUITES:
        return SUITES[(env, name)]
    others = [e for e, n in SUITES if n == name]
    hint = f"is a {others[0]} suite; use it with --env {others[0]}" if others else "is not a suite"
    raise ValueError(f"--suite {name}: {hint} (the {env} suites are {', '.join(suite_names(env))})")


def build_suite(env: EnvKind, name: str, ctx: SuiteContext) -> tuple[Episode, ...]:
    """The episodes of a registered suite."""
    return suite_def(env, name).build(ctx)


def paper_suite(seed: int = 0) -> tuple[Episode, ...]:
    """The three named scenes of ``docs/theory.md``, "The gap trap" and "Figure 1 of the paper"."""
    return _paper(SuiteContext(seed=seed))


def random_suite(episodes: int, seed: int = 0, env_args: EnvArgs = ()) -> tuple[Episode, ...]:
    """``episodes`` random scenes and starts of ``RantzerNav`` from evaluation seed ``seed``."""
    return _random(SuiteContext(seed=seed, episodes=episodes, env_args=env_args))


def random_episodes(
    seeds: Sequence[int],
    env_args: EnvArgs = (),
    env_version: int = 1,
    formation: FormationSpec | None = None,
    *,
    ctx: SuiteContext | None = None,
) -> tuple[Episode, ...]:
    """The ``random`` suite's episode of every reset seed in ``seeds`` (any seeds, e.g. a training run's own
    evaluation list): the env's random scene and start of the seed (drawn in ``ctx``, default one of
    ``env_args`` and ``env_version``), or ``formation``'s seeded random start."""
    if formation is not None:
        return tuple(Episode("random", k, int(s), formation) for k, s in enumerate(seeds))
    ctx = ctx if ctx is not None else SuiteContext(env_args=env_args, env_version=env_version)
    return tuple(Episode("random", k, int(s), ctx.env_draw(int(s))) for k, s in enumerate(seeds))


def file_suite(
    paths: Sequence[str | Path],
    episodes: int | None,
    seed: int = 0,
    env_args: EnvArgs = (),
    *,
    ctx: SuiteContext | None = None,
) -> tuple[Episode, ...]:
    """One episode per scene file with a start, ``episodes`` seeded starts (drawn by the env) otherwise."""
    ctx = ctx if ctx is not None else SuiteContext(seed=seed, episodes=episodes, env_args=env_args)
    out: list[Episode] = []
    for path in paths:
        scene = load_nav_scene(path)
        if scene.name == "custom":
            scene = dataclasses.replace(scene, name=Path(path).stem)
        try:
            ctx.draw_env().reset(seed=evaluation_seed(ctx.seed), options={"scene": scene})
        except ValueError as exc:
            raise ValueError(f"scene file {str(path)!r}: {exc}") from None
        if scene.start is not None:
            out.append(Episode(FILES_SUITE, len(out), evaluation_seed(ctx.seed), scene, env_scene=scene))
            continue
        for s in ctx.seeds():
            out.append(Episode(FILES_SUITE, len(out), s, ctx.env_draw(s, scene), env_scene=scene))
    return tuple(out)
