"""From ``rantzer bench`` options to a validated :class:`BenchPlan`, and its execution into the outputs."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.bench.metrics import EpisodeResult
from rantzer_envs.bench.parallel import run_jobs
from rantzer_envs.bench.runner import (
    DEFAULT_MAX_STEPS,
    DEFAULT_STALL_SPEED,
    DEFAULT_STALL_WINDOW,
    FORMATION_MAX_STEPS,
    Job,
    JobResult,
    RunSettings,
    split_jobs,
)
from rantzer_envs.bench.safe_gains import attach_safe_gains
from rantzer_envs.bench.specs import PolicySpec, check_policy, parse_policy
from rantzer_envs.bench.suites import (
    EVAL_SEED_BASE,
    EnvArgs,
    Episode,
    file_suite,
    formation_suite,
    paper_suite,
    random_suite,
)
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene

SHIPPED_PPO = Path("baselines") / "models" / "ppo-RantzerNav-v0.zip"
DEFAULT_CHUNK = 100
SINGLE_CHUNK = 20
MAX_DEFAULT_WORKERS = 8


@dataclass(frozen=True)
class BenchPlan:
    """Everything a benchmark run needs, validated.

    Attributes
    ----------
    env : {"nav", "formation"}
    policies : tuple of PolicySpec
    suites : dict of str to tuple of Episode
    settings : RunSettings
    workers, backend, address, chunk
        Parallel execution (results never depend on them).
    sweep : tuple of float or None
        Gain factors ``k_a / (M m1)`` of ``--sweep-gain``.
    plot_episodes : int
        Random-suite episodes plotted per suite.
    plots : bool
    config : dict
        The options as recorded in ``results.json``.
    """

    env: str
    policies: tuple[PolicySpec, ...]
    suites: dict[str, tuple[Episode, ...]]
    settings: RunSettings
    workers: int
    backend: str
    address: str | None
    chunk: int | None
    sweep: tuple[float, ...] | None
    plot_episodes: int
    plots: bool
    config: dict[str, Any]


def shipped_checkpoint(name: str = SHIPPED_PPO.name) -> Path | None:
    """``baselines/models/NAME`` in the working directory or the source checkout, if present."""
    import rantzer_envs

    for root in (Path.cwd(), Path(rantzer_envs.__file__).resolve().parents[1]):
        path = root / SHIPPED_PPO.parent / name
        if path.is_file():
            return path
    return None


def _sb3_default(name: str) -> list[str]:
    ckpt = shipped_checkpoint(name)
    if ckpt is None:
        return []
    try:
        ckpt = ckpt.relative_to(Path.cwd())
    except ValueError:
        pass
    return [f"sb3:PPO:{ckpt}"]


def default_policies(env: str, formation: str | None = None) -> list[str]:
    """The embedded default policies: the analytic ones and the shipped PPO checkpoint when it exists.

    Navigation: ``baselines/models/ppo-RantzerNav-v0.zip``; formation ``PRESET``:
    ``baselines/models/ppo-formation-PRESET.zip``.
    """
    if env == "formation":
        return ["analytic:paper", "zero", *_sb3_default(f"ppo-formation-{formation or 'square'}.zip")]
    return ["analytic:paper", "analytic:safe", *_sb3_default(SHIPPED_PPO.name)]


def parse_sweep(text: str) -> tuple[float, ...]:
    """``LO:HI:N`` to ``N`` factors evenly spaced from ``LO`` to ``HI`` (geometric when ``HI / LO > 20``)."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(f"--sweep-gain {text!r}: must be LO:HI:N, e.g. 0.5:20:8") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi) or n < 2:
        raise ValueError(f"--sweep-gain {text!r}: needs 0 < LO < HI and N >= 2")
    grid = np.geomspace(lo, hi, n) if hi / lo > 20 else np.linspace(lo, hi, n)
    return tuple(float(f) for f in grid)


RESERVED_ENV_ARGS = (
    "scene",
    "formation",
    "start",
    "max_cycles",
    "max_episode_steps",
    "render_mode",
    "num_envs",
)


def parse_env_args(items: list[str] | None, env: str) -> tuple[tuple[str, Any], ...]:
    """``KEY=VALUE`` strings to env keyword arguments (values by ``yaml.safe_load``), checked on the env."""
    import yaml

    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValueError(f"--env-arg {item!r}: must be KEY=VALUE, e.g. dt=0.05")
        if key in RESERVED_ENV_ARGS:
            raise ValueError(f"--env-arg {item!r}: {key} is set by the bench (use the suite options)")
        try:
            out[key] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f"--env-arg {item!r}: VALUE is not valid YAML") from None
    args = tuple(sorted(out.items()))
    if args:
        try:
            if env == "nav":
                from rantzer_envs.envs.nav.single import RantzerNavEnv

                RantzerNavEnv(**out)
            else:
                from rantzer_envs.envs.formation.env import FormationEnv

                FormationEnv(formation="square", **out)
        except TypeError as exc:
            raise ValueError(f"--env-arg: {exc}") from None
    return args


def _policies(args: argparse.Namespace, env_args: tuple[tuple[str, Any], ...]) -> tuple[PolicySpec, ...]:
    texts = args.policy or default_policies(args.env, args.formation)
    specs = [parse_policy(t, args.env) for t in texts]
    seen: set[str] = set()
    for s in specs:
        if s.text in seen:
            raise ValueError(f"--policy {s.text!r}: given twice")
        seen.add(s.text)
        if s.kind == "sb3":
            _check_sb3_spaces(s, args, env_args)  # loads it (once per process)
        else:
            check_policy(s)
    return tuple(specs)


def _check_sb3_spaces(spec: PolicySpec, args: argparse.Namespace, env_args: EnvArgs) -> None:
    """The checkpoint must take the env's (per-agent) observations and give its 2-d actions."""
    from rantzer_envs.bench.actors import sb3_model

    model = sb3_model(spec)
    if args.env == "nav":
        from rantzer_envs.envs.nav.single import RantzerNavEnv

        env: Any = RantzerNavEnv(**dict(env_args))
        obs_space, act_space, name = env.observation_space, env.action_space, "RantzerNav"
    else:
        from rantzer_envs.envs.formation.env import FormationEnv

        env = FormationEnv(formation=args.formation or "square", **dict(env_args))
        agent = env.possible_agents[0]
        obs_space, act_space, name = (
            env.observation_space(agent),
            env.action_space(agent),
            "the formation env",
        )
    want_obs, got_obs = obs_space.shape, getattr(model.observation_space, "shape", None)
    want_act, got_act = act_space.shape, getattr(model.action_space, "shape", None)
    if got_obs != want_obs or got_act != want_act:
        raise ValueError(
            f"policy {spec.text!r}: checkpoint {spec.path!r} takes observations {got_obs} and gives actions "
            f"{got_act}; {name} has observations {want_obs} and actions {want_act}"
        )


def _nav_suites(
    args: argparse.Namespace, episodes: int, seed: int, env_args: tuple[tuple[str, Any], ...]
) -> dict[str, tuple[Episode, ...]]:
    names = list(args.suite or ([] if args.scene else ["paper", "random"]))
    if "preset" in names:
        raise ValueError("--suite preset: is a formation suite; use it with --env formation")
    suites: dict[str, tuple[Episode, ...]] = {}
    for name in dict.fromkeys(names):
        suites[name] = paper_suite(seed) if name == "paper" else random_suite(episodes, seed, env_args)
    if args.scene:
        suites["files"] = file_suite(args.scene, episodes, seed, env_args)
    return suites


def _formation_suites(args: argparse.Namespace, episodes: int, seed: int) -> dict[str, tuple[Episode, ...]]:
    from rantzer_envs.scenes.formations import formation_spec

    if args.scene:
        raise ValueError("--scene: scene files are navigation scenes; the formation env takes --formation")
    names = list(args.suite or [])
    if "paper" in names:
        msg = "--suite paper: the paper suite holds navigation scenes; use --suite preset or random"
        raise ValueError(msg)
    spec = formation_spec(args.formation or "square")
    if not names:
        names = ["preset", "random"] if spec.start is not None else ["random"]
    return {name: formation_suite(spec, name, episodes, seed) for name in dict.fromkeys(names)}


def default_workers() -> int:
    """The CPU count, at most :data:`MAX_DEFAULT_WORKERS`."""
    return max(1, min(MAX_DEFAULT_WORKERS, os.cpu_count() or 1))


def build_plan(args: argparse.Namespace) -> BenchPlan:
    """Validate the options of ``rantzer bench``; every bad input raises ``ValueError`` (exit code 2)."""
    workers = default_workers() if args.workers is None else int(args.workers)
    if args.formation is not None and args.env != "formation":
        raise ValueError(f"--formation {args.formation!r}: needs --env formation")
    if args.address is not None and args.backend != "ray":
        raise ValueError(f"--address {args.address!r}: needs --backend ray")
    if args.sweep_gain is not None and args.env != "nav":
        raise ValueError("--sweep-gain: sweeps the navigation gain k_a; not available with --env formation")
    if args.plot_episodes < 0:
        raise ValueError(f"--plot-episodes {args.plot_episodes}: must be >= 0")
    from rantzer_envs.bench.cli import DEFAULT_EPISODES

    episodes = DEFAULT_EPISODES if args.episodes is None else int(args.episodes)
    seed = EVAL_SEED_BASE if args.seed is None else int(args.seed)
    if seed < EVAL_SEED_BASE:
        msg = f"--seed {seed}: evaluation seeds must be >= {EVAL_SEED_BASE} (training's are below)"
        raise ValueError(msg)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r}: exists and is not a directory")
    env_args = parse_env_args(args.env_arg, args.env)
    settings = RunSettings(
        max_steps=(DEFAULT_MAX_STEPS if args.env == "nav" else FORMATION_MAX_STEPS)
        if args.max_steps is None
        else args.max_steps,
        stall_speed=DEFAULT_STALL_SPEED if args.stall_speed is None else args.stall_speed,
        stall_window=DEFAULT_STALL_WINDOW if args.stall_window is None else args.stall_window,
        env_args=env_args,
    )
    sweep = parse_sweep(args.sweep_gain) if args.sweep_gain is not None else None
    policies = _policies(args, env_args)
    if args.env == "nav":
        suites = _nav_suites(args, episodes, seed, env_args)
    else:
        suites = _formation_suites(args, episodes, seed)
    config = {
        "env": args.env,
        "formation": args.formation,
        "episodes": episodes,
        "seed": seed,
        "suites": list(suites),
        "scene_files": list(args.scene or []),
        "max_steps": settings.max_steps,
        "stall_speed": settings.stall_speed,
        "stall_window": settings.stall_window,
        "env_args": dict(env_args),
        "workers": workers,
        "backend": args.backend,
        "sweep_gain": list(sweep) if sweep else None,
    }
    return BenchPlan(
        env=args.env,
        policies=policies,
        suites=suites,
        settings=settings,
        workers=workers,
        backend=args.backend,
        address=args.address,
        chunk=args.chunk,
        sweep=sweep,
        plot_episodes=args.plot_episodes,
        plots=not args.no_plots,
        config=config,
    )


def _jobs(plan: BenchPlan, policies: tuple[PolicySpec, ...], record: bool) -> list[Job]:
    jobs: list[Job] = []
    for policy in policies:
        for name, episodes in plan.suites.items():
            chunk = plan.chunk or (DEFAULT_CHUNK if policy.batched else SINGLE_CHUNK)
            keep = 0 if not record else (len(episodes) if name != "random" else plan.plot_episodes)
            jobs += split_jobs(policy, episodes, plan.settings, chunk=chunk, record=keep)
    return jobs


def _scene_info(episode: Episode) -> dict[str, Any]:
    info: dict[str, Any] = {"scene": episode.scene_name, "episode": episode.episode, "seed": episode.seed}
    scene = episode.scene
    if isinstance(scene, NavScene):
        info["paper_bound"] = gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)
        info["safe_gain"] = episode.safe_gain
        info["start"] = list(scene.start) if scene.start is not None else None
        info["goal"] = list(scene.goal)
    return info


def _suite_block(episodes: tuple[Episode, ...], name: str) -> dict[str, Any]:
    block: dict[str, Any] = {"episodes": len(episodes), "seeds": [episodes[0].seed, episodes[-1].seed]}
    if name == "random" and len(episodes) > 10:
        ratios = [
            e.safe_gain / b
            for e in episodes
            if e.safe_gain is not None and isinstance(e.scene, NavScene)
            for b in [gain_bound_single(e.scene.repulsion, e.scene.radii, e.scene.robot_radius)]
            if b > 0
        ]
        block["safe_over_paper_bound_median"] = float(np.median(ratios)) if ratios else None
        block["scenes"] = [_scene_info(e) for e in episodes[:10]]
    else:
        block["scenes"] = [_scene_info(e) for e in episodes]
    return block


def execute(plan: BenchPlan, out: Path, *, quiet: bool, started: float) -> dict[str, Any]:
    """Run the plan and write ``results.json``, ``episodes.csv`` and the plots into ``out``."""
    from rantzer_envs.bench import output
    from rantzer_envs.bench.progress import progress_bar
    from rantzer_envs.bench.sweep import sweep_block, sweep_policies

    out.mkdir(parents=True, exist_ok=True)
    wants_safe = any(p.gain == "safe" for p in plan.policies) or plan.sweep is not None
    needs_safe = plan.env == "nav" and wants_safe
    suites = plan.suites
    if needs_safe:
        suites = attach_safe_gains(suites, out / "safe_gains.json", workers=plan.workers)
        plan = dataclasses.replace(plan, suites=suites)
    jobs = _jobs(plan, plan.policies, record=plan.plots)
    n_main = len(jobs)
    sweep_specs = sweep_policies(plan.sweep) if plan.sweep else ()
    jobs += _jobs(plan, sweep_specs, record=False)
    total = sum(len(j.episodes) for j in jobs)
    with progress_bar(total, disable=quiet or total < 50 or not sys.stderr.isatty()) as tick:
        job_results = run_jobs(
            jobs,
            workers=plan.workers,
            backend=plan.backend,
            address=plan.address,
            progress=tick,
        )
    main_results, sweep_results, records = _collect(job_results, n_main)
    suite_blocks = {name: _suite_block(eps, name) for name, eps in suites.items()}
    sweep = sweep_block(plan.sweep, sweep_results, suites) if plan.sweep else None
    doc = output.build_results(
        main_results,
        policies=[p.text for p in plan.policies],
        suites=suite_blocks,
        config=plan.config,
        sweep=sweep,
        wall_seconds=time.perf_counter() - started,
    )
    output.write_json(doc, out / "results.json")
    output.write_csv(main_results + sweep_results, out / "episodes.csv")
    if plan.plots:
        _plots(plan, records, out, sweep)
    if not quiet:
        output.print_table(doc)
    return doc


Records = dict[tuple[str, int], dict[str, tuple[EpisodeResult, FloatArray]]]


def _collect(
    results: list[JobResult],
    n_main: int,
) -> tuple[list[EpisodeResult], list[EpisodeResult], Records]:
    main: list[EpisodeResult] = []
    sweep: list[EpisodeResult] = []
    records: Records = {}
    for k, res in enumerate(results):
        (main if k < n_main else sweep).extend(res.results)
        for r, traj in zip(res.results, res.trajectories):
            if traj is not None:
                records.setdefault((r.suite, r.episode), {})[r.policy] = (r, traj)
    return main, sweep, records


def _plots(
    plan: BenchPlan,
    records: Records,
    out: Path,
    sweep: dict[str, Any] | None,
) -> None:
    from rantzer_envs.bench import output

    for name, episodes in plan.suites.items():
        panels = []
        for e in episodes:
            runs = records.get((name, e.episode))
            if runs:
                nav = isinstance(e.scene, NavScene)
                trajs = {p: (r, t[:, 0] if nav else t) for p, (r, t) in runs.items()}
                panels.append((e.scene, trajs))
        if panels:
            path = out / f"trajectories-{name}.png"
            output.plot_trajectories(panels, path, title=f"rantzer bench: {name} suite")
    if sweep is not None:
        output.plot_sweep(sweep, out / "sweep-gain.png")
