"""Roll out a job - one policy on a list of suite episodes - into one :class:`EpisodeResult` per episode.

Batched policies run their navigation episodes as rows of ``RantzerNavVectorEnv`` (one per shared
``env_scene``), the others one ``RantzerNavEnv`` at a time; a formation episode has a row per agent. Every
episode is seeded by its own seed and checked to start where its suite says, so results depend neither on the
batching nor on the chunking, and policies on different versions or engines stay paired."""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from rantzer_envs.bench.actors import make_actor
from rantzer_envs.bench.episodes import EnvArgs, EnvKind, Episode
from rantzer_envs.bench.metrics import EpisodeResult
from rantzer_envs.bench.safe_gains import formation_k_f, stiffness
from rantzer_envs.bench.specs import (
    DEFAULT_ENV_VERSION,
    PolicySpec,
    check_env_version,
    load_policy,
    obs_kwargs,
    parse_policy,
)
from rantzer_envs.bench.tracker import SUCCESS, Tracker
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.envs.nav.config import NavConfig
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
#: Episodes per job: batched policies, and policies stepped one env at a time.
DEFAULT_CHUNK = 100
SINGLE_CHUNK = 20
#: RantzerNav's default ``dt``: navigation and formation_v1 step budgets and windows are counted at it.
NAV_REFERENCE_DT = float(NavConfig().dt)


@dataclass(frozen=True)
class RunSettings:
    """How episodes are stepped (``docs/bench.md``, "Outcomes"): the step budget, the stall detector
    (``stall_speed x v_max`` for ``stall_window`` steps) and the oscillation test (``confine_window`` steps in a
    box of ``confine_steps`` step lengths; 0 disables it), counted at RantzerNav's default ``dt`` (scaled to the
    same simulated time at another), and the env's keyword arguments."""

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
    """One policy on some episodes: ``batched`` (None: as the policy can) steps them together in the batched
    env, ``record`` says per episode whether its trajectory is kept (the plots), ``env_version`` is the
    ``RantzerNav`` version of a navigation job (None: 1)."""

    policy: PolicySpec
    episodes: tuple[Episode, ...]
    settings: RunSettings
    batched: bool | None = None
    record: tuple[bool, ...] = ()
    env_version: int | None = None

    def episode_env_args(self, episode: Episode) -> EnvArgs:
        """The keyword arguments of an episode's navigation env: the run's, the job's ``version``, and the
        episode's own (its suite's) over them."""
        version = DEFAULT_ENV_VERSION if self.env_version is None else check_env_version(self.env_version)
        base = (*self.settings.env_args, ("version", version))
        return tuple({**dict(base), **dict(episode.env_args)}.items()) if episode.env_args else base


@dataclass(frozen=True)
class JobResult:
    """Results of a :class:`Job`, in episode order, with the recorded trajectories ``(T + 1, R, 2)``."""

    results: tuple[EpisodeResult, ...]
    trajectories: tuple[FloatArray | None, ...]


class Frame(NamedTuple):
    """What ``B`` episodes of ``R`` robots (1 for navigation) tell the tracker after a reset or a step."""

    obs: np.ndarray  #: observations, shape (B, D)
    positions: FloatArray  #: robot positions, shape (B, R, 2)
    success: np.ndarray  #: the env's ``is_success``, shape (B,)
    collision: np.ndarray  #: shape (B,)
    truncated: np.ndarray  #: shape (B,)
    clearance: FloatArray  #: surface distance to the nearest obstacle, wall or robot, shape (B,)
    distance: FloatArray  #: goal distance (formation: the largest edge error), shape (B,)
    reward: FloatArray  #: the env's reward (formation: the agents' mean), shape (B,) (0 at a reset)
    heading: FloatArray | None = None  #: robot headings (rad), shape (B, R); None: robots without a heading


def _column(value: Any, rows: int, dtype: Any = np.float64) -> np.ndarray:
    return np.asarray(value, dtype=dtype).reshape(rows)


class NavSim:
    """Navigation episodes that share an ``env_scene``: the rows of one batched env (``batched``), or one
    episode at a time in a single env built with that scene (so it senses what a batched row does: the sensing
    range and observation bound of a fixed scene are that scene's). Every engine plays the episode it is
    given: row ``b`` is reset with its episode's seed and its scene and start (``options={"episodes": ...}``,
    a single env ``options={"scene": ...}``), so a policy on either version plays the suite's episodes."""

    def __init__(self, episodes: Sequence[Episode], env_args: EnvArgs, batched: bool) -> None:
        from rantzer_envs.envs.nav.single import RantzerNavEnv
        from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv

        scene = episodes[0].env_scene
        self.batched = batched
        self.rows = len(episodes) if batched else 1
        if batched:
            self.env: Any = RantzerNavVectorEnv(num_envs=self.rows, scene=scene, **dict(env_args))
        else:
            self.env = RantzerNavEnv(scene=scene, **dict(env_args))
        self.dt, self.reference_dt = float(self.env.config.dt), NAV_REFERENCE_DT
        self.v_max = float(self.env.config.v_max)
        self.omega_max = float(getattr(self.env.config, "omega_max", 0.0))  # v0 has no heading

    def _frame(self, obs: Any, info: dict[str, Any], truncated: Any = None, reward: Any = None) -> Frame:
        n, no = self.rows, np.zeros(self.rows, dtype=bool)
        return Frame(
            obs.reshape(n, -1),
            np.asarray(self.env.positions if self.batched else self.env.position).reshape(n, 1, 2),
            no if truncated is None else _column(info["is_success"], n, bool),
            no if truncated is None else _column(info["collision"], n, bool),
            no if truncated is None else _column(truncated, n, bool),
            _column(info["clearance"], n),
            _column(info["distance"], n),
            np.zeros(n) if reward is None else _column(reward, n),
            None if "heading" not in info else _column(info["heading"], n).reshape(n, 1),
        )

    def reset(self, episodes: Sequence[Episode]) -> Frame:
        """The frame of the episodes' starts."""
        if self.batched:
            given = {"episodes": [e.scene for e in episodes]}
            obs, info = self.env.reset(seed=[e.seed for e in episodes], options=given)
        else:
            obs, info = self.env.reset(seed=episodes[0].seed, options={"scene": episodes[0].scene})
        return self._frame(obs, info)

    def step(self, actions: np.ndarray) -> Frame:
        """One env step of every row with ``actions (B, 2)``."""
        act = np.asarray(actions if self.batched else actions[0], dtype=np.float32)
        obs, reward, _terminated, truncated, info = self.env.step(act)
        return self._frame(obs, info, truncated, reward)


class FormationSim:
    """One formation episode in :class:`~rantzer_envs.envs.formation.env.FormationEnv`; agents are the rows."""

    def __init__(self, spec: FormationSpec, random_start: bool, max_steps: int, env_args: EnvArgs = ()) -> None:
        from rantzer_envs.envs.formation.env import FormationEnv

        start = "random" if random_start else "spec"
        self.env = FormationEnv(formation=spec, start=start, max_cycles=max_steps, **dict(env_args))
        self.spec = spec
        self.dt = self.reference_dt = float(self.env.config.dt)  # formation budgets are in the env's own steps
        self.v_max = float(self.env.config.v_max)
        self.agents = list(self.env.possible_agents)
        self.rows = len(self.agents)

    def _frame(self, obs: dict[str, Any], infos: dict[str, Any], trunc: bool = False, reward: float = 0.0) -> Frame:
        from scipy.spatial import cKDTree

        q, info = self.env.q, infos[self.agents[0]]
        dist = np.asarray(cKDTree(q).query(q, k=2)[0], dtype=np.float64)
        return Frame(
            np.stack([obs[a] for a in self.agents]),
            q[None].copy(),
            np.array([bool(info["is_success"])]),
            np.array([bool(info["collision"])]),
            np.array([bool(trunc)]),
            np.array([float(np.min(dist[:, 1])) - 2.0 * self.spec.robot_radius]),
            np.array([float(np.max(self.env.edge_errors()))]),
            np.array([reward]),
        )

    def reset(self, episodes: Sequence[Episode]) -> Frame:
        return self._frame(*self.env.reset(seed=episodes[0].seed))

    def step(self, actions: np.ndarray) -> Frame:
        act = {a: np.asarray(actions[k], dtype=np.float32) for k, a in enumerate(self.agents)}
        obs, rewards, _term, trunc, infos = self.env.step(act)
        return self._frame(obs, infos, trunc[self.agents[0]], float(np.mean([rewards[a] for a in self.agents])))


def formation_engine(kernels: str = "numpy", **kwargs: Any) -> Any:
    """``formation_v1``'s engine at ``B = 1`` (numpy kernels: the suites' draws; ``"auto"``: playing)."""
    from rantzer_envs.envs.formation.v1.engine import FormationBatch

    return FormationBatch(1, kernels=kernels, autoreset=False, **kwargs)


class FormationV1Sim:
    """One ``formation_v1`` episode in the batched engine at ``B = 1`` (the agents are the rows), reset with
    its start. Budgets and windows count steps at ``dt = 0.1``; an analytic policy stiffer than the paper gain
    runs at the default ``dt`` over ``sqrt(stiffness)`` (``docs/bench.md``, "Formation suites")."""

    def __init__(self, episode: Episode, env_args: EnvArgs, obs_kwargs: dict[str, Any], stiff: float = 1.0) -> None:
        spec = episode.scene
        assert isinstance(spec, FormationSpec) and spec.start is not None
        kwargs = {**dict(env_args), **obs_kwargs, **dict(episode.env_args)}
        kwargs.update(formation=spec, scene=episode.env_scene, max_cycles=2**31 - 1)
        if stiff > 1.0 and "dt" not in kwargs:
            from rantzer_envs.envs.formation.v1.config import FormationV1Config

            kwargs["dt"] = FormationV1Config.from_kwargs(**kwargs).dt / math.sqrt(stiff)
        self.engine = formation_engine("auto", **kwargs)
        self.env = self.engine
        self.spec = spec
        cfg = self.engine.config
        self.dt, self.reference_dt = float(cfg.dt), NAV_REFERENCE_DT
        self.v_max = float(cfg.v_max)
        self.rows = spec.num_robots
        self.goal_task = cfg.task == "goal"
        self._arena = np.asarray(cfg.arena, dtype=np.float64)
        self._edges, self._offsets = spec.edge_array, spec.offset_array
        self._slots: FloatArray | None = None
        self._centers, self._radii = np.zeros((0, 2)), np.zeros(0)

    def _frame(self, obs: Any, info: dict[str, Any], trunc: Any = None, reward: Any = None) -> Any:
        q = self.engine.positions[0]
        r_a = self.spec.robot_radius
        diff = q[:, None] - q[None]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)
        np.fill_diagonal(d2, np.inf)
        gaps = [
            math.sqrt(float(d2.min())) - 2 * r_a,
            float(min((q - self._arena[0]).min(), (self._arena[1] - q).min())) - r_a,
        ]
        if len(self._radii):
            to = q[:, None] - self._centers[None]
            gaps.append(float(np.min(np.sqrt(np.einsum("ijk,ijk->ij", to, to)) - self._radii)) - r_a)
        return Frame(
            np.asarray(obs[0]),
            q[None],
            np.asarray(info["is_success"], dtype=bool).reshape(1),
            np.array([bool(np.any(info["collision"]))]),
            np.zeros(1, dtype=bool) if trunc is None else np.asarray(trunc, dtype=bool).reshape(1),
            np.array([min(gaps)]),
            np.array([self.error(q)]),
            np.zeros(1) if reward is None else np.array([float(np.mean(reward))]),
        )

    def error(self, q: FloatArray) -> float:
        """The largest edge error ``|q_i - q_j - c_ij|`` (and goal-slot error ``|q_i - q* - c_i|``, goal task)."""
        err = q[self._edges[:, 0]] - q[self._edges[:, 1]] - self._offsets
        out = float(np.einsum("ij,ij->i", err, err).max())
        if self._slots is not None:
            gap = q - self._slots
            out = max(out, float(np.einsum("ij,ij->i", gap, gap).max()))
        return math.sqrt(out)

    def reset(self, episodes: Sequence[Episode]) -> Any:
        assert self.spec.start is not None
        obs, info = self.engine.reset(seed=episodes[0].seed, options={"start": np.array(self.spec.start)})
        self._slots = self.engine.goals[0] + self.engine.desired[0] if self.goal_task else None
        world = self.engine.obstacles[0]  # the episode's, once reset
        self._centers, self._radii = world[:, :2], world[:, 2]
        return self._frame(obs, info)

    def step(self, actions: np.ndarray) -> Any:
        obs, reward, _term, trunc, info = self.engine.step(np.asarray(actions, dtype=np.float64)[None])
        return self._frame(obs, info, trunc, reward)


def make_sim(episode: Episode, env_args: EnvArgs, policy: Any) -> FormationV1Sim:
    """The engine of ``episode`` for ``policy`` (a ``PolicySpec``); ``ValueError`` in one line when an ``sb3:``
    checkpoint's ``obs_kwargs`` do not fit the episode."""
    extra = obs_kwargs(policy) if policy.kind == "sb3" else {}
    stiff = 1.0
    if policy.kind == "analytic":
        assert isinstance(episode.scene, FormationSpec)
        stiff = stiffness(episode.scene, formation_k_f(episode.scene, policy.gain, policy.factor, episode.safe_gain))
    try:
        return FormationV1Sim(episode, env_args, extra, stiff)
    except ValueError as exc:
        if not extra:
            raise
        raise ValueError(
            f"policy {policy.text!r}: its obs_kwargs {extra} do not fit episode {episode.episode} of suite "
            f"{episode.suite!r} ({str(exc).splitlines()[0]})"
        ) from None


def _steps(count: int, sim: Any) -> int:
    """``count`` steps at the reference ``dt`` of the sim, in its own steps (the same simulated time)."""
    return max(1, round(count * sim.reference_dt / sim.dt))


def _batches(job: Job, batched: bool) -> list[tuple[Any, list[int]]]:
    """``(sim key, episode rows)`` of every batch stepped together, in episode order of their first row."""
    if isinstance(job.episodes[0].scene, FormationSpec):  # formation_v1: an engine per episode (its own shape)
        return [(e.suite != "preset" if job.env_version == 0 else b, [b]) for b, e in enumerate(job.episodes)]
    if not batched:  # one env per (env_args, env_scene), as the batched run
        return [((e.env_args, e.env_scene), [b]) for b, e in enumerate(job.episodes)]
    groups: dict[Any, list[int]] = {}
    for b, e in enumerate(job.episodes):
        groups.setdefault((e.env_scene, e.env_args), []).append(b)
    return list(groups.items())


def _make_sim(job: Job, episodes: list[Episode], batched: bool) -> Any:
    spec = episodes[0].scene
    if isinstance(spec, FormationSpec) and job.env_version == 0:
        return FormationSim(spec, episodes[0].suite != "preset", job.settings.max_steps + 1, job.settings.env_args)
    if isinstance(spec, FormationSpec):
        return make_sim(episodes[0], job.settings.env_args, job.policy)
    return NavSim(episodes, job.episode_env_args(episodes[0]), batched)


def _check_starts(job: Job, episodes: list[Episode], start: Frame) -> None:
    """Every episode starts where its suite says (so policies on different versions or engines stay paired)."""
    for k, episode in enumerate(episodes):
        scene = episode.scene
        assert scene.start is not None
        got, want = start.positions[k].reshape(-1, 2), np.asarray(scene.start, dtype=np.float64).reshape(-1, 2)
        if not np.allclose(got, want, rtol=0.0, atol=1e-9):
            raise RuntimeError(
                f"policy {job.policy.text!r}: episode {episode.episode} of suite {episode.suite!r} (seed "
                f"{episode.seed}) starts at {start.positions[k, 0].tolist()}, not at the suite's {scene.start}"
            )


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
        frame: Frame = sim.step(actions)
        obs = frame.obs
        tracker.update(*frame[1:])
    tracker.finish()


def _result(job: Job, episode: Episode, tracker: Tracker, b: int, sim: Any) -> EpisodeResult:
    steps = int(tracker.steps[b])
    scene = episode.scene
    straight, final = math.nan, float(tracker.distance[b])  # formation: the last step's formation error
    if isinstance(scene, NavScene):
        assert scene.start is not None
        goal = np.asarray(scene.goal, dtype=np.float64)
        straight = float(np.linalg.norm(goal - np.asarray(scene.start, dtype=np.float64)))
        final = float(np.linalg.norm(goal - tracker.last[b][0]))
    return EpisodeResult(
        policy=job.policy.text,
        suite=episode.suite,
        scene=episode.scene_name,
        episode=episode.episode,
        seed=episode.seed,
        outcome=tracker.outcome(b),
        steps=steps,
        time_to_goal=steps * sim.dt if int(tracker.status[b]) == SUCCESS else math.nan,
        path_length=float(tracker.path[b]),
        straight_line=straight,
        min_clearance=float(tracker.min_clearance[b]),
        control_effort=float(tracker.effort[b]),
        final_distance=final,
        episode_return=float(tracker.returns[b]),
    )


def run_job(job: Job, model: Any = None) -> JobResult:
    """Run one job in this process (every backend calls this): its checkpoint or module is loaded here and
    dropped with it, unless ``model`` (an object in memory) is given; ``job.batched`` None: batched when the
    policy can."""
    if not job.episodes:
        return JobResult((), ())
    with _one_torch_thread(job.policy.kind == "sb3"):
        return _run_job(job, model)


@contextlib.contextmanager
def _one_torch_thread(sb3: bool) -> Iterator[None]:
    """An ``sb3:`` job predicts with one torch thread (restored after): its forward passes are a few rows wide,
    and torch's intra-op threads on cores that the other workers (or other jobs) keep busy cost far more than
    they give (a 16-robot formation episode at load 4 took 4x the wall time with torch's default threads)."""
    if not sb3:
        yield
        return
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _run_job(job: Job, model: Any) -> JobResult:
    model = model if model is not None else load_policy(job.policy)
    formation = isinstance(job.episodes[0].scene, FormationSpec)
    if formation and job.env_version is None:  # a formation episode with a world is a formation_v1 episode
        job = dataclasses.replace(job, env_version=0 if job.episodes[0].env_scene is None else 1)
    batched = not formation and (job.policy.takes_batches(model) if job.batched is None else job.batched)
    record = np.zeros(len(job.episodes), dtype=bool)
    record[: len(job.record)] = job.record[: len(job.episodes)]
    results: list[Any] = [None] * len(job.episodes)
    trajectories: list[FloatArray | None] = [None] * len(job.episodes)
    sims: dict[Any, Any] = {}
    s = job.settings
    for key, rows in _batches(job, batched):
        episodes = [job.episodes[b] for b in rows]
        sim = sims[key] if key in sims else sims.setdefault(key, _make_sim(job, episodes, batched))
        start = sim.reset(episodes)
        if not formation or job.env_version == 1:
            _check_starts(job, episodes, start)
        tracker = Tracker(
            start.positions,
            distance=start.distance,
            dt=sim.dt,
            stall_speed=s.stall_speed * sim.v_max,
            window=_steps(s.stall_window, sim),
            confine_side=s.confine_steps * sim.v_max * sim.dt,
            confine_window=_steps(s.confine_window, sim),
            clearance=start.clearance,
            record=record[rows],
            stall_turn=s.stall_speed * getattr(sim, "omega_max", 0.0),
            heading=start.heading,
        )
        rows_arg = sim.rows if formation else None
        actor = make_actor(job.policy, episodes, rows=rows_arg, env=sim.env, batched=batched or formation, model=model)
        _rollout(sim, actor, tracker, start.obs, job)
        for k, b in enumerate(rows):
            results[b] = _result(job, job.episodes[b], tracker, k, sim)
            trajectories[b] = tracker.trajectory(k)
    return JobResult(tuple(results), tuple(trajectories))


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
    """Cut a policy's episodes into jobs of ``chunk`` episodes (whatever the worker count), recording the
    first ``record`` episodes of every suite."""
    if chunk < 1:
        raise ValueError(f"chunk={chunk!r}: must be >= 1")
    version = None if env_version is None else check_env_version(env_version)
    return [
        Job(
            policy, part, settings, batched=batched, record=tuple(e.episode < record for e in part), env_version=version
        )
        for part in (episodes[lo : lo + chunk] for lo in range(0, len(episodes), chunk))
    ]


def play(
    policy: PolicySpec | str,
    episodes: Sequence[Episode],
    settings: RunSettings | None = None,
    *,
    env_version: int | None = None,
    model: Any = None,
    batched: bool | None = None,
    chunk: int = DEFAULT_CHUNK,
) -> tuple[EpisodeResult, ...]:
    """Play ``policy`` (a spec, or its string for the episodes' env) on ``episodes`` in this process, in the jobs
    a bench run cuts, and return one :class:`EpisodeResult` per episode. ``model``: an object with an SB3-style
    ``predict`` played as the ``sb3``/``module`` spec (``batched = True`` on it: it takes batches); ``batched``
    forces (or forbids) the batched env."""
    formation = bool(episodes) and isinstance(episodes[0].scene, FormationSpec)
    spec = parse_policy(policy, "formation" if formation else "nav") if isinstance(policy, str) else policy
    if model is not None and spec.kind not in ("sb3", "module"):
        raise ValueError(f"policy {spec.text!r}: only sb3 and module policies are objects")
    jobs = split_jobs(
        spec, tuple(episodes), settings or RunSettings(), chunk=chunk, batched=batched, env_version=env_version
    )
    return tuple(r for job in jobs for r in run_job(job, model).results)


def succeeds(policy: str, episode: Episode, env_args: EnvArgs) -> bool:
    """Whether ``policy`` on version 1 of the episode's env (the bench's default settings) reaches its goal."""
    env: EnvKind = "formation" if isinstance(episode.scene, FormationSpec) else "nav"
    job = Job(parse_policy(policy, env), (episode,), RunSettings(env_args=env_args), env_version=1)
    return run_job(job).results[0].outcome == "success"
