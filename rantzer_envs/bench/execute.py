""":func:`run`: a :class:`~rantzer_envs.bench.config.BenchConfig` in, :class:`~rantzer_envs.bench.report.Results`
out, and the backends that run its jobs in processes (spawn) or Ray tasks. Jobs are cut before any backend
sees them and every episode has its own seed, so results never depend on the workers or the backend."""

from __future__ import annotations

import dataclasses
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from rantzer_envs.bench.config import BenchConfig
from rantzer_envs.bench.plan import Plan, build_plan
from rantzer_envs.bench.report import Results, collect, sweep_policies
from rantzer_envs.bench.rollout import Job, JobResult, run_job
from rantzer_envs.bench.safe_gains import attach_safe_gains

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

    ``config`` may be a :class:`Plan` already built. ``out``: write ``results.json``, ``episodes.csv``, the plots
    and the cache ``safe_gains.json`` there (as ``rantzer bench --out``). ``on_start(total episodes)`` is called
    once before the first episode, ``progress(n)`` after every job. ``ValueError`` on any bad input.

    Examples
    --------
    >>> from rantzer_envs.bench import BenchConfig, run
    >>> results = run(BenchConfig(suites=["paper"], policies=["analytic:k=0.2", "zero"], workers=1))
    >>> results.rate("analytic:k=0.2", "paper").count  # paper-fig1 reached; the two narrow gaps trap it
    1"""
    started = time.perf_counter()
    plan = config if isinstance(config, Plan) else build_plan(config)
    cfg = plan.config
    folder = Path(out) if out is not None else None
    if folder is not None and folder.exists() and not folder.is_dir():
        raise ValueError(f"out={str(folder)!r}: exists and is not a directory")
    safe = any(p.gain == "safe" and p.kind == "analytic" for p in plan.policies)
    if safe or cfg.sweep_gain is not None:
        cache = folder / "safe_gains.json" if folder is not None and cfg.env == "nav" else None
        plan = dataclasses.replace(plan, suites=attach_safe_gains(plan.suites, cache, workers=cfg.worker_count))
    main = plan.jobs(plan.policies, record=cfg.plots)
    jobs = main + plan.jobs(sweep_policies(cfg.factors), record=False)
    if on_start is not None:
        on_start(sum(len(j.episodes) for j in jobs))
    job_results: list[Any] = [None] * len(jobs)
    for k, result in _finished(jobs, cfg.worker_count, cfg.backend, cfg.address):
        job_results[k] = result
        if progress is not None:
            progress(len(jobs[k].episodes))
    results = collect(plan, job_results[: len(main)], job_results[len(main) :], time.perf_counter() - started)
    if folder is not None:
        results.write(folder)
    return results


def _finished(jobs: Sequence[Job], workers: int, backend: str, address: str | None) -> Iterator[tuple[int, JobResult]]:
    """``(job index, result)`` of every job, in the order they finish."""
    if backend == "ray":
        yield from _ray_finished(jobs, workers, address)
    elif workers == 1 or len(jobs) <= 1:
        yield from ((k, run_job(job)) for k, job in enumerate(jobs))
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(run_job, job): k for k, job in enumerate(jobs)}
            yield from ((futures[f], f.result()) for f in as_completed(futures))


def _check_reachable(address: str) -> None:
    """Fail fast (Ray retries for minutes) when ``HOST:PORT`` or ``ray://HOST:PORT`` takes no connection."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto" and other forms are Ray's to resolve
    try:
        with socket.create_connection((host, int(port)), timeout=5.0):
            pass
    except OSError as exc:
        raise ValueError(f"--address {address!r}: no Ray cluster reachable there ({exc})") from None


def _ray_finished(jobs: Sequence[Job], workers: int, address: str | None) -> Iterator[tuple[int, JobResult]]:
    try:
        import ray
    except ImportError as exc:
        raise ValueError(f"--backend ray needs ray (pip install rantzer-envs[ray]): {exc}") from None
    if address is not None:
        _check_reachable(address)
    started_here = not ray.is_initialized()
    if started_here:
        init: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        init.update({"num_cpus": workers} if address is None else {"address": address})
        try:
            ray.init(**init)
        except Exception as exc:  # a bad address or a cluster that refuses us is bad input
            raise ValueError(f"--backend ray: cannot connect to Ray ({type(exc).__name__}: {exc})") from None
    try:
        remote = ray.remote(num_cpus=1)(run_job)
        refs = {remote.remote(job): k for k, job in enumerate(jobs)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield from ((refs[ref], ray.get(ref)) for ref in done)
    finally:
        if started_here:
            ray.shutdown()
