""":func:`run`: a :class:`~rantzer_envs.bench.config.BenchConfig` in, :class:`~rantzer_envs.bench.results.Results`
out - the whole benchmark as a library call (``rantzer bench`` is a thin layer over it)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

from rantzer_envs.bench import report
from rantzer_envs.bench.config import BenchConfig
from rantzer_envs.bench.metrics import EpisodeResult
from rantzer_envs.bench.parallel import run_jobs
from rantzer_envs.bench.plan import Plan, build_plan, suite_block
from rantzer_envs.bench.results import Results, Run, Trajectories
from rantzer_envs.bench.runner import JobResult
from rantzer_envs.bench.safe_gains import attach_safe_gains
from rantzer_envs.bench.sweep import sweep_block, sweep_policies

#: ``progress(n)`` is called with the number of episodes of every finished job.
Progress = Callable[[int], None]


def run(
    config: BenchConfig | Plan,
    *,
    out: str | Path | None = None,
    progress: Progress | None = None,
    on_start: Callable[[int], None] | None = None,
) -> Results:
    """Run a benchmark: every policy on every suite episode, then the rates, intervals and paired tests.

    Parameters
    ----------
    config : BenchConfig or Plan
        The run (a :class:`Plan` is a config already validated by :func:`~rantzer_envs.bench.plan.build_plan`).
    out : path, optional
        Write ``results.json``, ``episodes.csv`` and the plots there (as ``rantzer bench --out``), and keep the
        auditor's safe gains in ``out/safe_gains.json`` for later runs. None: nothing is written
        (``Results.write`` writes later).
    progress : callable, optional
        Called with the episode count of every finished job.
    on_start : callable, optional
        Called once with the total episode count, before the first episode runs.

    Raises
    ------
    ValueError
        On any bad input (a policy that does not load, a scene file that does not parse, ...).

    Examples
    --------
    >>> from rantzer_envs.bench import BenchConfig, run
    >>> results = run(BenchConfig(suites=["paper"], policies=["analytic:k=0.2", "zero"], workers=1))
    >>> results.rate("analytic:k=0.2", "paper").count  # paper-fig1 reached; the two narrow gaps trap it
    1
    """
    started = time.perf_counter()
    plan = config if isinstance(config, Plan) else build_plan(config)
    cfg = plan.config
    folder = Path(out) if out is not None else None
    if folder is not None and folder.exists() and not folder.is_dir():
        raise ValueError(f"out={str(folder)!r}: exists and is not a directory")
    if cfg.env == "nav" and (any(p.gain == "safe" for p in plan.policies) or cfg.sweep_gain is not None):
        cache = folder / "safe_gains.json" if folder is not None else None
        plan = dataclasses.replace(plan, suites=attach_safe_gains(plan.suites, cache, workers=cfg.worker_count))
    jobs = plan.jobs(plan.policies, record=cfg.plots)
    n_main = len(jobs)
    jobs += plan.jobs(sweep_policies(cfg.factors), record=False)
    if on_start is not None:
        on_start(sum(len(j.episodes) for j in jobs))
    job_results = run_jobs(jobs, workers=cfg.worker_count, backend=cfg.backend, address=cfg.address, progress=progress)
    main, swept, trajectories = _collect(job_results, n_main)
    sampled = [name for name in plan.suites if plan.sampled(name)]
    sweep = sweep_block(cfg.factors, swept, plan.suites, sampled) if cfg.factors else None
    doc = report.build_results(
        main,
        policies=[p.text for p in plan.policies],
        suites={
            name: suite_block(eps, plan.sampled(name), plan.suite_settings(name).max_steps)
            for name, eps in plan.suites.items()
        },
        config=plan.config_block(),
        sweep=sweep,
        wall_seconds=time.perf_counter() - started,
    )
    results = Results(
        plan=plan,
        episodes=tuple(main + swept),
        document=doc,
        trajectories=trajectories,
        notes=list(plan.notes),
    )
    if folder is not None:
        results.write(folder)
    return results


def _collect(results: list[JobResult], n_main: int) -> tuple[list[EpisodeResult], list[EpisodeResult], Trajectories]:
    main: list[EpisodeResult] = []
    sweep: list[EpisodeResult] = []
    trajectories: Trajectories = {}
    for k, res in enumerate(results):
        (main if k < n_main else sweep).extend(res.results)
        for r, traj in zip(res.results, res.trajectories):
            if traj is not None:
                trajectories.setdefault((r.suite, r.episode), {})[r.policy] = Run(r, traj)
    return main, sweep, trajectories
