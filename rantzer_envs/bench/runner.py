"""Run a job - one policy on a list of suite episodes - and return one :class:`EpisodeResult` per episode.

Batched-capable policies (analytic, SB3, random, zero, user objects with ``batched = True``) run their
episodes as rows of the native batched navigation env; the others step one env at a time. Every
episode is seeded by its own seed, so results do not depend on the batching (``tests/bench``). A navigation
job runs on its ``env_version``; every episode is checked to start where its suite says (the pairing of
policies that run on different versions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rantzer_envs.bench.actors import Loaded, make_actor
from rantzer_envs.bench.episodes import EnvArgs, Episode
from rantzer_envs.bench.metrics import EpisodeResult
from rantzer_envs.bench.sims import FormationSim, NavBatchSim, NavSingleSim, Start, Step, nav_start_goal
from rantzer_envs.bench.specs import PolicySpec
from rantzer_envs.bench.tracker import SUCCESS, Tracker
from rantzer_envs.bench.versions import DEFAULT_ENV_VERSION, check_env_version
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import FormationSpec, NavScene
from rantzer_envs.validation import as_int, as_real

#: Default episode budget (the registered ``max_episode_steps`` of RantzerNav-v0 and -v1).
DEFAULT_MAX_STEPS = 1000
#: Default budget of a formation episode (paper-fig2 needs about 1,600 steps of the env's default dt).
FORMATION_MAX_STEPS = 3000
#: Default stall detector: speed below 0.005 v_max for 30 consecutive steps (3 s at RantzerNav's dt = 0.1).
DEFAULT_STALL_SPEED = 0.005
DEFAULT_STALL_WINDOW = 30
#: Default oscillation test: 100 steps inside a box of two step lengths.
DEFAULT_CONFINE_STEPS = 2.0
DEFAULT_CONFINE_WINDOW = 100


@dataclass(frozen=True)
class RunSettings:
    """How episodes are stepped.

    Attributes
    ----------
    max_steps : int
        Step budget of an episode (``timeout`` after it). Navigation step counts (this, ``stall_window``,
        ``confine_window``) are at RantzerNav's default ``dt = 0.1``; at another ``dt``
        (``--env-arg dt=...``) they are scaled to the same simulated time.
    stall_speed : float
        Fraction of the env's ``v_max`` below which a speed is slow; an episode slow for ``stall_window``
        consecutive steps away from the goal is ``stalled``.
    stall_window : int
        Steps of the stall window.
    confine_steps : float
        An episode whose robots stay ``confine_window`` steps inside a box of side ``confine_steps``
        step lengths (``v_max dt``) is ``stalled`` too (oscillation in a trap); 0 disables the test.
    confine_window : int
        Steps of that test.
    env_args : tuple of (str, value)
        Keyword arguments of the env (``--env-arg``), e.g. ``(("dt", 0.05),)``.
    """

    max_steps: int = DEFAULT_MAX_STEPS
    stall_speed: float = DEFAULT_STALL_SPEED
    stall_window: int = DEFAULT_STALL_WINDOW
    confine_steps: float = DEFAULT_CONFINE_STEPS
    confine_window: int = DEFAULT_CONFINE_WINDOW
    env_args: EnvArgs = ()

    def __post_init__(self) -> None:
        for name in ("max_steps", "stall_window", "confine_window"):
            as_int(getattr(self, name), name, minimum=1)
        for name in ("stall_speed", "confine_steps"):
            object.__setattr__(self, name, as_real(getattr(self, name), name, minimum=0.0))


@dataclass(frozen=True)
class Job:
    """One policy on some episodes.

    Attributes
    ----------
    policy : PolicySpec
    episodes : tuple of Episode
    settings : RunSettings
    batched : bool or None
        Step the episodes together in the batched env (None: when the policy can act on batches).
    record : tuple of bool
        Per episode, whether its trajectory is returned (for the plots).
    env_version : int or None
        The ``RantzerNav`` version of a navigation job (None: the bench's default, 1); unused by formations.
    """

    policy: PolicySpec
    episodes: tuple[Episode, ...]
    settings: RunSettings
    batched: bool | None = None
    record: tuple[bool, ...] = ()
    env_version: int | None = None

    @property
    def nav_env_args(self) -> EnvArgs:
        """``settings.env_args`` with the job's ``version``: the keyword arguments of its navigation env."""
        version = DEFAULT_ENV_VERSION if self.env_version is None else check_env_version(self.env_version)
        return (*self.settings.env_args, ("version", version))

    def episode_env_args(self, episode: Episode) -> EnvArgs:
        """:attr:`nav_env_args` with the episode's own (its suite's) arguments over them."""
        if not episode.env_args:
            return self.nav_env_args
        return tuple({**dict(self.nav_env_args), **dict(episode.env_args)}.items())


@dataclass(frozen=True)
class JobResult:
    """Results of a :class:`Job`, in episode order, with the recorded trajectories ``(T + 1, R, 2)``."""

    results: tuple[EpisodeResult, ...]
    trajectories: tuple[FloatArray | None, ...]


def _record_mask(job: Job) -> np.ndarray:
    mask = np.zeros(len(job.episodes), dtype=bool)
    mask[: len(job.record)] = job.record[: len(job.episodes)]
    return mask


def _steps(count: int, sim: Any) -> int:
    """``count`` steps at the reference ``dt`` of the sim, in its own steps (the same simulated time)."""
    return max(1, round(count * sim.reference_dt / sim.dt))


def _rollout(sim: Any, actor: Any, tracker: Tracker, obs: np.ndarray, job: Job) -> None:
    """Step ``sim`` with ``actor`` until every episode has ended or the step budget is spent."""
    for _ in range(_steps(job.settings.max_steps, sim)):
        active = tracker.active
        if not active.any():
            break
        actions = np.array(actor(obs), dtype=np.float64)
        if actions.shape[0] == active.shape[0]:
            # rows whose episode ended hold still: no new episodes after the env's auto-reset, and the
            # terminal observation (e.g. at contact) may not give a finite action
            actions[~active] = 0.0
        if not np.all(np.isfinite(actions)):
            raise ValueError(f"policy {job.policy.text!r}: returned a non-finite action")
        step: Step = sim.step(actions)
        obs = step.obs
        tracker.update(
            step.positions, step.success, step.collision, step.truncated, step.clearance, step.distance, step.reward
        )
    tracker.finish()


def _check_starts(job: Job, episodes: list[Episode], start: Start) -> None:
    """Every episode starts where its suite says (so policies on different versions stay paired)."""
    for k, episode in enumerate(episodes):
        scene = episode.scene
        assert isinstance(scene, NavScene)
        if not np.allclose(start.positions[k, 0], nav_start_goal(scene)[0], rtol=0.0, atol=1e-9):
            raise RuntimeError(
                f"policy {job.policy.text!r}: episode {episode.episode} of suite {episode.suite!r} (seed "
                f"{episode.seed}) starts at {start.positions[k, 0].tolist()}, not at the suite's {scene.start}"
            )


def _nav_result(job: Job, episode: Episode, tracker: Tracker, b: int, dt: float) -> EpisodeResult:
    scene = episode.scene
    assert isinstance(scene, NavScene)
    start, goal = nav_start_goal(scene)
    final = tracker.last[b, 0]
    straight = float(np.linalg.norm(goal - start))
    return _result(job, episode, tracker, b, dt, straight, float(np.linalg.norm(goal - final)))


def _result(
    job: Job, episode: Episode, tracker: Tracker, b: int, dt: float, straight: float, final: float
) -> EpisodeResult:
    steps = int(tracker.steps[b])
    success = int(tracker.status[b]) == SUCCESS
    return EpisodeResult(
        policy=job.policy.text,
        suite=episode.suite,
        scene=episode.scene_name,
        episode=episode.episode,
        seed=episode.seed,
        outcome=tracker.outcome(b),
        steps=steps,
        time_to_goal=steps * dt if success else math.nan,
        path_length=float(tracker.path[b]),
        straight_line=straight,
        min_clearance=float(tracker.min_clearance[b]),
        control_effort=float(tracker.effort[b]),
        final_distance=final,
        episode_return=float(tracker.returns[b]),
    )


def _tracker(settings: RunSettings, sim: Any, start: Start, record: np.ndarray) -> Tracker:
    return Tracker(
        start.positions,
        distance=start.distance,
        dt=sim.dt,
        stall_speed=settings.stall_speed * sim.v_max,
        window=_steps(settings.stall_window, sim),
        confine_side=settings.confine_steps * sim.v_max * sim.dt,
        confine_window=_steps(settings.confine_window, sim),
        clearance=start.clearance,
        record=record,
    )


def _run_nav_batched(job: Job, loaded: Loaded) -> JobResult:
    record = _record_mask(job)
    groups: dict[tuple[NavScene | None, EnvArgs], list[int]] = {}
    for b, e in enumerate(job.episodes):
        groups.setdefault((e.env_scene, e.env_args), []).append(b)
    results: list[EpisodeResult | None] = [None] * len(job.episodes)
    trajectories: list[FloatArray | None] = [None] * len(job.episodes)
    for rows in groups.values():
        episodes = [job.episodes[b] for b in rows]
        sim = NavBatchSim(episodes, job.episode_env_args(episodes[0]))
        start = sim.reset()
        _check_starts(job, episodes, start)
        obs = start.obs
        tracker = _tracker(job.settings, sim, start, record[rows])
        _rollout(sim, make_actor(job.policy, episodes, env=sim.env, loaded=loaded), tracker, obs, job)
        for k, b in enumerate(rows):
            results[b] = _nav_result(job, job.episodes[b], tracker, k, sim.dt)
            trajectories[b] = tracker.trajectory(k)
    return JobResult(tuple(r for r in results if r is not None), tuple(trajectories))


def _run_nav_single(job: Job, loaded: Loaded) -> JobResult:
    sims: dict[tuple[EnvArgs, NavScene | None], NavSingleSim] = {}  # one env per env_scene, as the batched run
    record = _record_mask(job)
    results, trajectories = [], []
    for b, episode in enumerate(job.episodes):
        key = (episode.env_args, episode.env_scene)
        if key not in sims:
            sims[key] = NavSingleSim(job.episode_env_args(episode), episode.env_scene)
        sim = sims[key]
        start = sim.reset(episode)
        _check_starts(job, [episode], start)
        obs = start.obs
        tracker = _tracker(job.settings, sim, start, record[b : b + 1])
        actor = make_actor(job.policy, [episode], env=sim.env, batched=False, loaded=loaded)
        _rollout(sim, actor, tracker, obs, job)
        results.append(_nav_result(job, episode, tracker, 0, sim.dt))
        trajectories.append(tracker.trajectory(0))
    return JobResult(tuple(results), tuple(trajectories))


def _run_formation(job: Job, loaded: Loaded) -> JobResult:
    record = _record_mask(job)
    results, trajectories = [], []
    sims: dict[bool, FormationSim] = {}
    for b, episode in enumerate(job.episodes):
        spec = episode.scene
        assert isinstance(spec, FormationSpec)
        random_start = episode.suite != "preset"
        if random_start not in sims:
            budget = job.settings.max_steps + 1
            sims[random_start] = FormationSim(spec, random_start, budget, job.settings.env_args)
        sim = sims[random_start]
        start = sim.reset(episode)
        obs = start.obs
        tracker = _tracker(job.settings, sim, start, record[b : b + 1])
        actor = make_actor(job.policy, [episode], rows=spec.num_robots, env=sim.env, loaded=loaded)
        _rollout(sim, actor, tracker, obs, job)
        results.append(_result(job, episode, tracker, 0, sim.dt, math.nan, sim.edge_error()))
        traj = tracker.trajectory(0)
        trajectories.append(traj)
    return JobResult(tuple(results), tuple(trajectories))


def is_batched(job: Job, loaded: Loaded | None = None) -> bool:
    """Whether the job's episodes are stepped together in the batched env."""
    if isinstance(job.episodes[0].scene, FormationSpec):
        return False
    if job.batched is not None:
        return job.batched
    return (loaded if loaded is not None else Loaded(job.policy)).batched()


def run_job(job: Job, loaded: Loaded | None = None) -> JobResult:
    """Run one job (in this process); the function every parallel backend calls.

    The policy's checkpoint or module is loaded here, once per job, and dropped with it; ``loaded`` (made with
    :meth:`Loaded.of`) runs an object already in memory instead (a model being trained).
    """
    if not job.episodes:
        return JobResult((), ())
    loaded = loaded if loaded is not None else Loaded(job.policy)
    if isinstance(job.episodes[0].scene, FormationSpec):
        return _run_formation(job, loaded)
    return _run_nav_batched(job, loaded) if is_batched(job, loaded) else _run_nav_single(job, loaded)


def split_jobs(
    policy: PolicySpec,
    episodes: tuple[Episode, ...],
    settings: RunSettings,
    *,
    chunk: int,
    record: int = 0,
    batched: bool | None = None,
    env_version: int | None = None,
) -> list[Job]:
    """Cut a policy's episodes into jobs of ``chunk`` episodes (fixed, whatever the worker count).

    The first ``record`` episodes of every suite have their trajectories recorded; navigation jobs run on
    ``env_version`` (None: the default, 1).
    """
    if chunk < 1:
        raise ValueError(f"chunk={chunk!r}: must be >= 1")
    version = None if env_version is None else check_env_version(env_version)
    jobs = []
    for lo in range(0, len(episodes), chunk):
        part = episodes[lo : lo + chunk]
        rec = tuple(e.episode < record for e in part)
        jobs.append(
            Job(policy=policy, episodes=part, settings=settings, batched=batched, record=rec, env_version=version)
        )
    return jobs
