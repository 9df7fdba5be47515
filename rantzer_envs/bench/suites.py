"""Scenario suites of ``rantzer bench``: named, seeded episode lists that every policy runs identically.

A suite is a tuple of :class:`Episode`, each carrying its scene (with the start filled in, for navigation)
and its reset seed. Every policy runs exactly these episodes (a paired design), so per-episode outcomes can
be compared between policies.

Suites live in the registry :data:`SUITES`, keyed by ``(env, name)``; a new suite is one
:class:`SuiteDef` entry there (a builder from a :class:`SuiteContext` to episodes). ``--suite`` offers the
registered names.

* ``paper`` (nav): ``paper-fig1``, ``paper-fig1-narrow`` and ``gap-trap`` from their own starts.
* ``random`` (nav, 200 episodes): scenes and starts drawn by ``RantzerNav``'s own random-scene generator
  (the training distribution: 8 obstacles, a quarter of them in narrow pairs).
* ``dense`` (nav, 100 episodes, ``RantzerNav-v1`` only): the env's own random scenes with the sizes of
  ``random`` (radii, arena) but :data:`DENSE_OBSTACLES` obstacles, each placed in a narrow pair with
  probability :data:`DENSE_NARROW_GAP_PROB` (``random_scenes`` of the env; the v1 sampler keeps every point
  in at most ``K`` zones).
* ``trap`` (nav, 50 episodes): random scenes with a planted gap trap, certified by the auditor: at the
  paper gain a spurious minimum exists and the start lies in its basin (:mod:`rantzer_envs.bench.trap`).
* ``forest`` (nav, 20 episodes, ``RantzerNav-v1`` only): the ``forest`` preset with seeded goals and starts
  at least :data:`FOREST_MIN_DISTANCE` apart (:mod:`rantzer_envs.bench.forest`).
* ``files`` (nav, from ``--scene FILE``): one episode per file with a start; ``--episodes`` seeded starts
  for a file without one.
* ``preset`` (formation): the preset's own start; ``random`` (formation): ``--episodes`` seeded starts.

``--episodes N`` sets the count of every counted suite of the run (``random``, ``dense``, ``trap``,
``forest``, formation ``random``, the seeded starts of a file without one); without it each suite has its
own default (:attr:`SuiteDef.episodes`). ``paper`` and ``preset`` are fixed.

Seeds: episode ``k`` of a suite is reset with ``evaluation_seed(S, k)`` (``--seed S``, any integer
``>= 0``), the evaluation stream of :mod:`rantzer_envs.seeding`, disjoint from every training seed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from rantzer_envs.bench.episodes import (
    DEFAULT_RANDOM_EPISODES,
    DENSE_EPISODES,
    DENSE_NARROW_GAP_PROB,
    DENSE_OBSTACLES,
    FILES_SUITE,
    FOREST_EPISODES,
    FOREST_MAX_STEPS,
    FOREST_MIN_DISTANCE,
    PAPER_SCENES,
    TRAP_EPISODES,
    EnvArgs,
    EnvKind,
    Episode,
    Scene,
    SuiteContext,
)
from rantzer_envs.bench.forest import forest_suite
from rantzer_envs.bench.trap import trap_suite
from rantzer_envs.scenes import NAV_PRESETS, load_nav_scene
from rantzer_envs.scenes.model import FormationSpec
from rantzer_envs.seeding import evaluation_seed

__all__ = [
    "DEFAULT_RANDOM_EPISODES",
    "DENSE_EPISODES",
    "DENSE_NARROW_GAP_PROB",
    "DENSE_OBSTACLES",
    "FILES_SUITE",
    "FOREST_EPISODES",
    "FOREST_MAX_STEPS",
    "FOREST_MIN_DISTANCE",
    "PAPER_SCENES",
    "SUITES",
    "TRAP_EPISODES",
    "EnvArgs",
    "EnvKind",
    "Episode",
    "Scene",
    "SuiteContext",
    "SuiteDef",
    "build_suite",
    "dense_env_args",
    "file_suite",
    "formation_suite",
    "paper_suite",
    "random_suite",
    "suite_def",
    "suite_names",
]


Builder = Callable[[SuiteContext], tuple[Episode, ...]]


@dataclass(frozen=True)
class SuiteDef:
    """A registered suite.

    Attributes
    ----------
    name : str
        The ``--suite`` name (and the suite's key in every output).
    env : {"nav", "formation"}
    build : callable
        ``build(context) -> tuple of Episode``.
    sampled : bool
        Episodes drawn from a distribution (many, alike): only the first ``--plot-episodes`` are
        plotted, ``results.json`` lists the first 10 scenes, and a gain sweep draws one curve for the
        whole suite. False: every episode is its own named scene (plotted, listed, one curve each).
    default : bool
        Run when no ``--suite`` (nor ``--scene``) is given (formation ``preset`` also needs a start).
    episodes : int or None
        The suite's episode count without ``--episodes`` (None: a fixed suite, ``--episodes`` does not
        apply).
    max_steps : int or None
        The suite's step budget without ``--max-steps`` (None: the env's, 1000 for navigation).
    env_versions : tuple of int
        The ``RantzerNav`` versions that take its scenes (``dense`` and ``forest`` have more obstacles than
        the ``K = 8`` rows ``RantzerNav-v0`` observes); a policy on another version skips the suite, with a
        note.
    """

    name: str
    env: EnvKind
    build: Builder
    sampled: bool = False
    default: bool = False
    episodes: int | None = None
    max_steps: int | None = None
    env_versions: tuple[int, ...] = (0, 1)


def _paper(ctx: SuiteContext) -> tuple[Episode, ...]:
    out = []
    for k, name in enumerate(PAPER_SCENES):
        scene = NAV_PRESETS[name]()
        out.append(Episode("paper", k, evaluation_seed(ctx.seed, k), scene, env_scene=scene))
    return tuple(out)


def _random(ctx: SuiteContext) -> tuple[Episode, ...]:
    return tuple(Episode("random", k, s, ctx.env_draw(s)) for k, s in enumerate(ctx.seeds()))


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
    return tuple(
        Episode("dense", k, s, ctx.env_draw(s, extra=extra, version=1), env_args=extra) for k, s in enumerate(seeds)
    )


def _formation_spec(ctx: SuiteContext) -> FormationSpec:
    if ctx.formation is None:
        from rantzer_envs.scenes.formations import formation_spec

        return formation_spec("square")
    return ctx.formation


def _formation_preset(ctx: SuiteContext) -> tuple[Episode, ...]:
    spec = _formation_spec(ctx)
    if spec.start is None:
        raise ValueError(f"--suite preset: formation {spec.name!r} has no start; use --suite random")
    return (Episode(suite="preset", episode=0, seed=evaluation_seed(ctx.seed), scene=spec),)


def _formation_random(ctx: SuiteContext) -> tuple[Episode, ...]:
    spec = _formation_spec(ctx)
    return tuple(Episode(suite="random", episode=k, seed=s, scene=spec) for k, s in enumerate(ctx.seeds()))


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
            forest_suite,
            sampled=True,
            episodes=FOREST_EPISODES,
            max_steps=FOREST_MAX_STEPS,
            env_versions=(1,),
        ),
        SuiteDef("preset", "formation", _formation_preset, default=True),
        SuiteDef(
            "random", "formation", _formation_random, sampled=True, default=True, episodes=DEFAULT_RANDOM_EPISODES
        ),
    )
}


def suite_names(env: EnvKind | None = None) -> tuple[str, ...]:
    """The registered suite names (of one env, or of all), in registry order."""
    return tuple(dict.fromkeys(name for e, name in SUITES if env is None or e == env))


def suite_def(env: EnvKind, name: str) -> SuiteDef:
    """The registered suite ``name`` of ``env``; ``ValueError`` naming the suites of that env otherwise."""
    if (env, name) in SUITES:
        return SUITES[(env, name)]
    others = [e for e, n in SUITES if n == name]
    hint = f"is a {others[0]} suite; use it with --env {others[0]}" if others else "is not a suite"
    raise ValueError(f"--suite {name}: {hint} (the {env} suites are {', '.join(suite_names(env))})")


def is_sampled(env: EnvKind, name: str) -> bool:
    """Whether suite ``name`` is a sampled one (``files`` is not)."""
    return (env, name) in SUITES and SUITES[(env, name)].sampled


def suite_max_steps(env: EnvKind, name: str) -> int | None:
    """The suite's own step budget (``forest``), or None (the run's; ``files``: always None)."""
    return SUITES[(env, name)].max_steps if (env, name) in SUITES else None


def suite_versions(env: EnvKind, name: str) -> tuple[int, ...]:
    """The ``RantzerNav`` versions that take the suite's scenes (``files``: both)."""
    return SUITES[(env, name)].env_versions if (env, name) in SUITES else (0, 1)


def build_suite(env: EnvKind, name: str, ctx: SuiteContext) -> tuple[Episode, ...]:
    """The episodes of a registered suite."""
    return suite_def(env, name).build(ctx)


def paper_suite(seed: int = 0) -> tuple[Episode, ...]:
    """The three named scenes of ``docs/theory.md``, "The gap trap" and "Figure 1 of the paper"."""
    return _paper(SuiteContext(seed=seed))


def random_suite(episodes: int, seed: int = 0, env_args: EnvArgs = ()) -> tuple[Episode, ...]:
    """``episodes`` random scenes and starts of ``RantzerNav`` from evaluation seed ``seed``."""
    return _random(SuiteContext(seed=seed, episodes=episodes, env_args=env_args))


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
            seed0 = evaluation_seed(ctx.seed)
            out.append(Episode(FILES_SUITE, len(out), seed0, scene, env_scene=scene))
            continue
        for s in ctx.seeds():
            out.append(Episode(FILES_SUITE, len(out), s, ctx.env_draw(s, scene), env_scene=scene))
    return tuple(out)


def formation_suite(spec: FormationSpec, suite: str, episodes: int, seed: int = 0) -> tuple[Episode, ...]:
    """Formation episodes: ``preset`` (the spec's own start) or ``random`` (seeded starts from the env)."""
    return build_suite("formation", suite, SuiteContext(seed=seed, episodes=episodes, formation=spec))
