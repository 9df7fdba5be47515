"""Spread benchmark jobs over processes (spawn-safe) or Ray tasks; results never depend on how.

Work is cut into :class:`~rantzer_envs.bench.runner.Job` s of a fixed number of episodes before any
backend sees it, and every episode is seeded by its own seed, so the per-episode results are the
same for ``--workers 1``, ``--workers N`` and ``--backend ray``. Results come back in job order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing import get_context
from typing import Any

from rantzer_envs.bench.runner import Job, JobResult, run_job
from rantzer_envs.validation import is_int

BACKENDS = ("process", "ray")
Progress = Callable[[int], None]


def run_jobs(
    jobs: Sequence[Job],
    *,
    workers: int = 1,
    backend: str = "process",
    address: str | None = None,
    progress: Progress | None = None,
) -> list[JobResult]:
    """Run ``jobs`` and return their results in job order.

    Parameters
    ----------
    jobs : sequence of Job
    workers : int
        Processes (``process`` backend; 1 runs in this process) or the CPUs of a local Ray cluster.
    backend : {"process", "ray"}
    address : str, optional
        Address of a running Ray cluster (``ray`` backend); None starts a local one.
    progress : callable, optional
        Called with the number of episodes of each finished job.
    """
    if not is_int(workers) or workers < 1:
        raise ValueError(f"workers={workers!r}: must be an integer >= 1")
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r}: must be one of {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ValueError(f"address={address!r}: only the ray backend takes a cluster address")
    tick = progress if progress is not None else (lambda _n: None)
    if backend == "ray":
        return _run_ray(jobs, workers, address, tick)
    if workers == 1 or len(jobs) <= 1:
        out = []
        for job in jobs:
            out.append(run_job(job))
            tick(len(job.episodes))
        return out
    return _run_processes(jobs, workers, tick)


def _run_processes(jobs: Sequence[Job], workers: int, tick: Progress) -> list[JobResult]:
    results: list[JobResult | None] = [None] * len(jobs)
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=get_context("spawn")) as pool:
        pending: dict[Future[JobResult], int] = {pool.submit(run_job, job): k for k, job in enumerate(jobs)}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                k = pending.pop(fut)
                results[k] = fut.result()
                tick(len(jobs[k].episodes))
    return [r for r in results if r is not None]


def _check_reachable(address: str) -> None:
    """Fail fast (Ray retries for minutes) when ``HOST:PORT`` or ``ray://HOST:PORT`` takes no connection."""
    import socket

    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto" and other forms are Ray's to resolve
    try:
        with socket.create_connection((host, int(port)), timeout=5.0):
            pass
    except OSError as exc:
        raise ValueError(f"--address {address!r}: no Ray cluster reachable there ({exc})") from None


def _run_ray(jobs: Sequence[Job], workers: int, address: str | None, tick: Progress) -> list[JobResult]:
    try:
        import ray
    except ImportError as exc:
        raise ValueError(f"--backend ray needs ray (pip install rantzer-envs[ray]): {exc}") from None
    if address is not None:
        _check_reachable(address)
    started_here = not ray.is_initialized()
    if started_here:
        init: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        if address is None:
            init["num_cpus"] = workers
        else:
            init["address"] = address
        try:
            ray.init(**init)
        except Exception as exc:  # a bad address or a cluster that refuses us is bad input
            raise ValueError(f"--backend ray: cannot connect to Ray ({type(exc).__name__}: {exc})") from None
    try:
        remote = ray.remote(num_cpus=1)(run_job)
        refs = [remote.remote(job) for job in jobs]
        index = {ref: k for k, ref in enumerate(refs)}
        results: list[JobResult | None] = [None] * len(jobs)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                k = index[ref]
                results[k] = ray.get(ref)
                tick(len(jobs[k].episodes))
        return [r for r in results if r is not None]
    finally:
        if started_here:
            ray.shutdown()
