"""The episode of a bench suite and what a suite builder is given: :class:`Episode` and :class:`SuiteContext`,
whose :meth:`~SuiteContext.env_draw` is the one place a suite's scenes and starts are drawn (the env's seeded
reset). The registry of suites is :mod:`rantzer_envs.bench.suites`."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

from rantzer_envs.scenes.model import FormationSpec, NavScene
from rantzer_envs.seeding import evaluation_seed
from rantzer_envs.validation import as_int

T = TypeVar("T")
R = TypeVar("R")
EnvKind = Literal["nav", "formation"]
Scene = NavScene | FormationSpec
EnvArgs = tuple[tuple[str, Any], ...]
#: Episodes of ``random`` without ``--episodes`` (and of :meth:`SuiteContext.seeds` without a count).
DEFAULT_RANDOM_EPISODES = 200


@dataclass(frozen=True)
class Episode:
    """One seeded episode of a suite: episode ``episode`` of suite ``suite``, reset with ``seed``, on ``scene``
    (a navigation scene always has its start). ``env_scene`` is what the env is given (the fixed scene, or None
    for the env's own random scene of the seed; formation_v1: the world); ``safe_gain`` is the auditor's, once
    computed; ``env_args`` are the suite's own env arguments over the run's (``dense``: its ``random_scenes``)."""

    suite: str
    episode: int
    seed: int
    scene: Scene
    env_scene: NavScene | None = None
    safe_gain: float | None = None
    env_args: EnvArgs = ()

    @property
    def scene_name(self) -> str:
        """The scene's label (its preset name, file name or ``random``)."""
        return self.scene.name


@dataclass
class SuiteContext:
    """What a suite builder gets: the evaluation seed, ``episodes`` (None: each suite's own count, read with
    :meth:`count`), the env arguments and version, and ``workers`` a costly builder may use (its episodes never
    depend on it). The envs that draw scenes and starts live as long as the context (one run)."""

    seed: int = 0
    episodes: int | None = None
    env_args: EnvArgs = ()
    formation: FormationSpec | None = None
    env_version: int = 1
    workers: int = 1
    _draw_envs: dict[EnvArgs, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        self.seed = as_int(self.seed, "seed", minimum=0)
        if self.episodes is not None:
            self.episodes = as_int(self.episodes, "episodes", minimum=1)
        self.workers = as_int(self.workers, "workers", minimum=1)

    def count(self, default: int) -> int:
        """The episode count of a counted suite: ``episodes``, or the suite's ``default``."""
        return default if self.episodes is None else self.episodes

    def draw_env(self, extra: EnvArgs = ()) -> Any:
        """The run's single ``RantzerNavEnv`` with ``env_args`` (``extra`` over them), made on first use: always
        version 1, whose seeded reset is the one episode sampler (every engine is then given its episodes)."""
        if extra not in self._draw_envs:
            from rantzer_envs.envs.nav.single import RantzerNavEnv

            kwargs = dict(sorted({**dict(self.env_args), **dict(extra)}.items()))
            self._draw_envs[extra] = RantzerNavEnv(**kwargs, version=1)
        return self._draw_envs[extra]

    def env_draw(self, seed: int, scene: NavScene | None = None, extra: EnvArgs = ()) -> NavScene:
        """The scene (with its start) a ``RantzerNav`` env has after ``reset(seed=seed)``: its own random scene
        (``scene=None``; ``extra``: a suite's arguments), or ``scene`` with the start the env draws."""
        env = self.draw_env(extra)
        env.reset(seed=seed, options={"scene": scene})
        q = env.position
        assert env.scene is not None
        return env.scene.with_start((float(q[0]), float(q[1])))

    def seeds(self, count: int | None = None) -> list[int]:
        """The reset seeds of ``count`` episodes (default: ``episodes``, or 200) of the evaluation stream."""
        n = count if count is not None else self.count(DEFAULT_RANDOM_EPISODES)
        return [evaluation_seed(self.seed, k) for k in range(n)]


def parallel_map(fn: Callable[[T], R], items: Sequence[T], workers: int) -> list[R]:
    """``[fn(x) for x in items]``, over ``workers`` spawned processes when it pays (more than two items); the
    suites' costly builders and the auditor's safe gains, pure functions of their items, use it."""
    if workers <= 1 or len(items) <= 2:
        return [fn(x) for x in items]
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    with ProcessPoolExecutor(max_workers=min(workers, len(items)), mp_context=get_context("spawn")) as pool:
        return list(pool.map(fn, items, chunksize=max(1, len(items) // (4 * workers))))
