"""Scenario suites of ``rantzer bench``: lists of seeded episodes that every policy runs identically.

A suite is a tuple of :class:`Episode`, each carrying its scene (with the start filled in, for
navigation) and its seed. Every policy is run on exactly these episodes (paired design), so
per-episode outcomes can be compared between policies.

Seeds. Evaluation seeds are ``>= EVAL_SEED_BASE = 1_000_000``; training code must keep its seeds
below that, so no evaluation episode is ever a training episode.

* ``paper``: ``paper-fig1``, ``paper-fig1-narrow`` and ``gap-trap`` from their own starts.
* ``random``: ``--episodes N`` scenes and starts drawn by ``RantzerNav-v0``'s own random-scene
  generator (the training distribution) from seeds ``S, S + 1, ..., S + N - 1`` (``--seed S``,
  default ``EVAL_SEED_BASE``).
* ``files``: one episode per ``--scene FILE`` with a start; ``--episodes`` seeded starts for a file
  without one.
* formation ``random``: ``--episodes N`` seeded initial configurations of ``--formation PRESET``;
  formation ``preset``: the preset's own start.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rantzer_envs.scenes import NAV_PRESETS, load_nav_scene
from rantzer_envs.scenes.model import FormationSpec, NavScene

#: Lowest evaluation seed; training seeds must stay below it.
EVAL_SEED_BASE = 1_000_000
PAPER_SCENES = ("paper-fig1", "paper-fig1-narrow", "gap-trap")
NAV_SUITES = ("paper", "random")
FORMATION_SUITES = ("preset", "random")

Scene = NavScene | FormationSpec
EnvArgs = tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class Episode:
    """One seeded episode of a suite.

    Attributes
    ----------
    suite : str
        Suite name (``paper``, ``random``, ``files``, ``preset``).
    episode : int
        Index within the suite.
    seed : int
        Seed of the env reset (and of the scene draw for random suites).
    scene : NavScene or FormationSpec
        The scene the episode runs on; a navigation scene always has its ``start`` set (drawn by the
        env's seeded reset when the scene or file gives none).
    env_scene : NavScene or None
        What the env is given: the fixed scene (its start may be None: the env draws it from the
        seed), or None for the env's own random scene of the seed. Formations: None.
    safe_gain : float or None
        The auditor's safe gain of the scene, once computed (``analytic:safe``, ``--sweep-gain``).
    """

    suite: str
    episode: int
    seed: int
    scene: Scene
    env_scene: NavScene | None = None
    safe_gain: float | None = None

    @property
    def scene_name(self) -> str:
        """The scene's label (its preset name, file name or ``random``)."""
        return self.scene.name


def _seed_range(episodes: int, seed: int) -> range:
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r}: must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < EVAL_SEED_BASE:
        msg = f"seed={seed!r}: evaluation seeds must be integers >= {EVAL_SEED_BASE} (never training seeds)"
        raise ValueError(msg)
    return range(seed, seed + episodes)


def env_draw(seed: int, scene: NavScene | None = None, env_args: EnvArgs = ()) -> NavScene:
    """The scene (with its start) a single ``RantzerNav-v0`` has after ``reset(seed=seed)``.

    ``scene=None``: the env's own random scene of that seed (the training distribution); a fixed
    scene without a start gets the start the env draws from the seed. ``env_args`` are the env's
    keyword arguments (``--env-arg``).
    """
    env = draw_env(env_args)
    env.reset(seed=seed, options={"scene": scene})
    q = env.position
    assert env.scene is not None
    return env.scene.with_start((float(q[0]), float(q[1])))


def draw_env(env_args: EnvArgs = ()) -> Any:
    """A single ``RantzerNavEnv`` with ``env_args`` (one per distinct ``env_args`` in this process)."""
    key = repr(env_args)
    if key not in _DRAW_ENVS:
        from rantzer_envs.envs.nav.single import RantzerNavEnv

        _DRAW_ENVS[key] = RantzerNavEnv(**dict(env_args))
    return _DRAW_ENVS[key]


_DRAW_ENVS: dict[str, Any] = {}


def paper_suite(seed: int = EVAL_SEED_BASE) -> tuple[Episode, ...]:
    """The three named scenes of THEORY 5 and 7, each from its own start."""
    out = []
    for k, name in enumerate(PAPER_SCENES):
        scene = NAV_PRESETS[name]()
        episode = Episode("paper", k, seed + k, scene, env_scene=scene)
        out.append(episode)
    return tuple(out)


def random_suite(episodes: int, seed: int = EVAL_SEED_BASE, env_args: EnvArgs = ()) -> tuple[Episode, ...]:
    """``episodes`` random scenes and starts of ``RantzerNav-v0``, seeds ``seed .. seed + episodes - 1``."""
    seeds = _seed_range(episodes, seed)
    return tuple(Episode("random", k, s, env_draw(s, None, env_args)) for k, s in enumerate(seeds))


def file_suite(
    paths: Sequence[str | Path], episodes: int, seed: int = EVAL_SEED_BASE, env_args: EnvArgs = ()
) -> tuple[Episode, ...]:
    """One episode per scene file with a start, ``episodes`` seeded starts (drawn by the env) otherwise."""
    out: list[Episode] = []
    seeds = _seed_range(episodes, seed)
    for path in paths:
        scene = load_nav_scene(path)
        if scene.name == "custom":
            scene = dataclasses.replace(scene, name=Path(path).stem)
        _check_env_accepts(scene, path, env_args)
        if scene.start is not None:
            out.append(Episode(suite="files", episode=len(out), seed=seed, scene=scene, env_scene=scene))
            continue
        for s in seeds:
            out.append(
                Episode(
                    suite="files",
                    episode=len(out),
                    seed=s,
                    scene=env_draw(s, scene, env_args),
                    env_scene=scene,
                )
            )
    return tuple(out)


def _check_env_accepts(scene: NavScene, path: str | Path, env_args: EnvArgs) -> None:
    try:
        draw_env(env_args).reset(seed=EVAL_SEED_BASE, options={"scene": scene})
    except ValueError as exc:
        raise ValueError(f"scene file {str(path)!r}: {exc}") from None


def formation_suite(
    spec: FormationSpec,
    suite: str,
    episodes: int,
    seed: int = EVAL_SEED_BASE,
) -> tuple[Episode, ...]:
    """Formation episodes: ``preset`` (the spec's own start) or ``random`` (seeded starts from the env)."""
    if suite == "preset":
        if spec.start is None:
            raise ValueError(f"--suite preset: formation {spec.name!r} has no start; use --suite random")
        return (Episode(suite="preset", episode=0, seed=seed, scene=spec),)
    if suite != "random":
        raise ValueError(f"suite={suite!r}: the formation env has the suites {', '.join(FORMATION_SUITES)}")
    seeds = _seed_range(episodes, seed)
    return tuple(Episode(suite="random", episode=k, seed=s, scene=spec) for k, s in enumerate(seeds))
