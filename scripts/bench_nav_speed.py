"""The navigation speed and memory figures of RantzerNav-v1, side by side with their peers in one process.

``run_nav_section(args)`` returns the printed lines (``scripts/bench_throughput.py`` runs it). Every figure
is a ratio to a peer measured in the same run: timings are the best of ``--nav-repeats`` interleaved
rounds (other processes on the machine bias both sides alike), random actions, episodes reset as they end.

| figure                                                    | peer                             | target  |
|-----------------------------------------------------------|----------------------------------|---------|
| v1 single env, random 8-obstacle scenes, step time         | CartPole-v1                      | <= 2x   |
| v1 single env, step time                                   | v0 single env (same scenes)      | <= 1x   |
| v1 single env on one 10^4-obstacle map, step time          | v1 single env, 8 obstacles       | <= 1.5x |
| v1 batched B = 1024, 8 obstacles, env-steps/s              | SyncVectorEnv of v1 single envs  | >= 30x  |
| v1 batched B = 1024, every row in one 10^4-obstacle map    | v1 batched, 8 obstacles          | >= 0.5x |
| memory of that 10^4-obstacle batched env                   |                                  | < 1 GB  |
| stretch: v1 batched B = 4096, 8 obstacles, env-steps/s     | v0 batched B = 4096              | >= 2.5x |

The batched v1 envs step on the compiled kernels when numba is installed (the ``fast`` extra; the printed
``kernels``), on numpy otherwise; v0 always steps on numpy.

The large map is a seeded random scene (:func:`big_scene`) at the density of the ``forest`` preset, without
a start, so every episode (and every batch row) starts at its own random free point.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import math
import os
import time
import tracemalloc
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import rantzer_envs  # noqa: F401  (registers the ids)
from rantzer_envs.envs.nav.compiled import compiled_kernels
from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.sampling import draw_scenes

V0_ID = "rantzer_envs:RantzerNav-v0"
V1_ID = "rantzer_envs:RantzerNav-v1"
#: Obstacles per unit area of the large map (the forest preset's: 2500 discs on 80 x 80).
BIG_DENSITY = 2500 / 6400
#: name -> (target, "max" if the figure must stay at or below it, "min" if at or above, unit).
TARGETS: dict[str, tuple[float, str, str]] = {
    "single_vs_cartpole": (2.0, "max", "x"),
    "single_v1_vs_v0": (1.0, "max", "x"),
    "single_big_vs_small": (1.5, "max", "x"),
    "batch_vs_sync": (30.0, "min", "x"),
    "batch_big_vs_small": (0.5, "min", "x"),
    "memory_gb": (1.0, "max", " GB"),
    "stretch_vs_v0": (2.5, "min", "x"),
}

Runner = Callable[[int], None]


def add_nav_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the navigation section (prefixed, so they do not clash with the formation ones)."""
    parser.add_argument("--nav-steps", type=int, default=20000, help="timed single-env steps per round")
    parser.add_argument("--nav-batch", type=int, default=1024, help="B of the batched comparisons")
    parser.add_argument("--nav-batch-steps", type=int, default=200, help="timed native batched steps per round")
    parser.add_argument("--nav-sync-steps", type=int, default=10, help="timed SyncVectorEnv steps per round")
    parser.add_argument("--nav-big-obstacles", type=int, default=10_000, help="obstacles of the large map")
    parser.add_argument("--nav-stretch-batch", type=int, default=4096, help="B of the stretch comparison (0: off)")
    parser.add_argument(
        "--nav-stretch-steps",
        type=int,
        default=200,
        help="timed stretch steps per round (long enough to hold the batched env's periodic scene passes)",
    )
    parser.add_argument("--nav-repeats", type=int, default=5, help="interleaved rounds; the best is reported")


def rss_bytes() -> int:
    """Resident set size of this process (Linux ``/proc``; ``ru_maxrss`` elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        import resource

        return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def big_scene(num_obstacles: int, seed: int = 0) -> NavScene:
    """A seeded random map of ``num_obstacles`` discs at :data:`BIG_DENSITY`, no start (random starts).

    Drawn by the env's own sampler with ``max_active=8``, so the default ``K = 8`` table always suffices.
    """
    half = 0.5 * math.sqrt(num_obstacles / BIG_DENSITY)
    spec = RandomScenes(num_obstacles=num_obstacles, half_size=half)
    drawn = draw_scenes([np.random.default_rng(seed)], spec, max_active=8)
    return dataclasses.replace(drawn.scene(0, spec), start=None, name=f"random-{num_obstacles}")


def make(env_id: str, **kwargs: Any) -> gym.Env:
    with warnings.catch_warnings():  # gymnasium warns that v0 is out of date: it is the peer here
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make(env_id, **kwargs)


def make_vec(env_id: str, num_envs: int, mode: str, **kwargs: Any) -> gym.vector.VectorEnv:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **kwargs)


def single_runner(env: gym.Env, actions: list[Any]) -> Runner:
    """``run(steps)``: that many steps of ``env`` (reset when an episode ends), cycling through ``actions``."""
    env.reset(seed=0)

    def run(steps: int) -> None:
        step, reset = env.step, env.reset
        for k in range(steps):
            _, _, terminated, truncated, _ = step(actions[k % len(actions)])
            if terminated or truncated:
                reset()

    return run


def vector_runner(env: gym.vector.VectorEnv, actions: np.ndarray) -> Runner:
    """``run(steps)``: that many batched steps (the env auto-resets), cycling through ``actions``."""
    env.reset(seed=0)

    def run(steps: int) -> None:
        for k in range(steps):
            env.step(actions[k % len(actions)])

    return run


def best_times(runners: dict[str, tuple[Runner, int]], repeats: int) -> dict[str, float]:
    """Best seconds per call of each runner over ``repeats`` interleaved rounds (after one warm-up call)."""
    best = {name: float("inf") for name in runners}
    for run, steps in runners.values():
        run(max(1, steps // 10))
    for _ in range(repeats):
        for name, (run, steps) in runners.items():
            gc.collect()
            t0 = time.perf_counter()
            run(steps)
            best[name] = min(best[name], (time.perf_counter() - t0) / steps)
    return best


def verdict(name: str, value: float) -> str:
    """``"(target <= 2x: met)"`` for figure ``name`` of :data:`TARGETS`."""
    target, kind, unit = TARGETS[name]
    ok = value <= target if kind == "max" else value >= target
    return f"(target {'<=' if kind == 'max' else '>='} {target:g}{unit}: {'met' if ok else 'MISSED'})"


def kernels_of(env: gym.vector.VectorEnv) -> str:
    """What a native batched env's step runs on: ``"numba"`` or ``"numpy"``."""
    return str(getattr(env.unwrapped, "kernels", "numpy"))


def measure_memory(scene: NavScene, num_envs: int, steps: int = 20) -> tuple[float, float, float, float]:
    """``(RSS growth, process RSS, traced peak, library RSS)`` in bytes of building, resetting and stepping a
    batched v1 env of ``num_envs`` rows on ``scene`` (traced: numpy and Python allocations, :mod:`tracemalloc`);
    the library RSS is what importing the compiled kernels (numba, if installed) added just before."""
    gc.collect()
    start = rss_bytes()
    compiled_kernels()
    before = rss_bytes()
    tracemalloc.start()
    env = make_vec(V1_ID, num_envs, "vector_entry_point", scene=scene)
    env.reset(seed=0)
    actions = np.random.default_rng(1).uniform(-1, 1, (steps, num_envs, 2)).astype(np.float32)
    for a in actions:
        env.step(a)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    after = rss_bytes()
    env.close()
    return float(after - before), float(after), float(peak), float(before - start)


def run_nav_section(args: argparse.Namespace) -> list[str]:
    """Every navigation speed and memory figure with its peer and target; returns the printed lines."""
    rng = np.random.default_rng(0)
    big = big_scene(args.nav_big_obstacles)
    m = len(big.obstacles)
    assert big.arena is not None
    side = big.arena[1][0] - big.arena[0][0]
    lines = [f"== navigation (random actions; large map: {m:,} obstacles on {side:.1f} x {side:.1f}) =="]
    nav_actions = list(rng.uniform(-1, 1, (4096, 2)).astype(np.float32))
    single = best_times(
        {
            "cartpole": (single_runner(gym.make("CartPole-v1"), rng.integers(0, 2, 4096).tolist()), args.nav_steps),
            "v0": (single_runner(make(V0_ID), nav_actions), args.nav_steps),
            "v1": (single_runner(make(V1_ID), nav_actions), args.nav_steps),
            "v1_big": (single_runner(make(V1_ID, scene=big), nav_actions), args.nav_steps),
        },
        args.nav_repeats,
    )
    us = {name: t * 1e6 for name, t in single.items()}
    r_cart, r_v0, r_big = (
        single["v1"] / single["cartpole"],
        single["v1"] / single["v0"],
        single["v1_big"] / single["v1"],
    )
    lines += [
        f"single env (gymnasium.make), us/step: CartPole-v1 {us['cartpole']:.2f}; v0 8 obstacles {us['v0']:.2f}; "
        f"v1 8 obstacles {us['v1']:.2f}; v1 {m:,}-obstacle map {us['v1_big']:.2f}",
        f"  v1 8 obstacles / CartPole-v1: ratio {r_cart:.2f}x {verdict('single_vs_cartpole', r_cart)}",
        f"  v1 / v0 (8 obstacles): ratio {r_v0:.2f}x {verdict('single_v1_vs_v0', r_v0)}",
        f"  v1 {m:,}-obstacle map / v1 8 obstacles: ratio {r_big:.2f}x {verdict('single_big_vs_small', r_big)}",
    ]
    b = args.nav_batch
    grew, total, peak, library = measure_memory(big, b)
    used = max(grew + library, peak) / 1e9
    lines.append(
        f"memory of v1 batched B={b} on the {m:,}-obstacle map (build, reset, 20 steps): RSS +{grew / 1e6:.1f} MB "
        f"(process {total / 1e6:.1f} MB; importing the compiled kernels before: +{library / 1e6:.1f} MB), "
        f"traced peak {peak / 1e6:.1f} MB {verdict('memory_gb', used)}"
    )
    batch_actions = rng.uniform(-1, 1, (64, b, 2)).astype(np.float32)
    v1_batched = make_vec(V1_ID, b, "vector_entry_point")
    batched = best_times(
        {
            "v1": (vector_runner(v1_batched, batch_actions), args.nav_batch_steps),
            "sync": (vector_runner(make_vec(V1_ID, b, "sync"), batch_actions), args.nav_sync_steps),
            "v1_big": (
                vector_runner(make_vec(V1_ID, b, "vector_entry_point", scene=big), batch_actions),
                args.nav_batch_steps,
            ),
            "v0": (vector_runner(make_vec(V0_ID, b, "vector_entry_point"), batch_actions), args.nav_batch_steps),
        },
        args.nav_repeats,
    )
    rate = {name: b / t for name, t in batched.items()}
    r_sync, r_bigb = rate["v1"] / rate["sync"], rate["v1_big"] / rate["v1"]
    lines += [
        f"v1 batched kernels: {kernels_of(v1_batched)} (numba: the `fast` extra; numpy without it)",
        f"batched B={b}, env-steps/s: v1 native 8 obstacles {rate['v1']:,.0f}; "
        f"SyncVectorEnv of v1 {rate['sync']:,.0f}; v1 native {m:,}-obstacle map {rate['v1_big']:,.0f}; "
        f"v0 native 8 obstacles {rate['v0']:,.0f}",
        f"  v1 native / SyncVectorEnv: speed-up {r_sync:.1f}x {verdict('batch_vs_sync', r_sync)}",
        f"  v1 {m:,}-obstacle map / v1 8 obstacles: ratio {r_bigb:.2f}x {verdict('batch_big_vs_small', r_bigb)}",
    ]
    n = args.nav_stretch_batch
    if n > 0:
        stretch_actions = rng.uniform(-1, 1, (16, n, 2)).astype(np.float32)
        envs = {name: make_vec(env_id, n, "vector_entry_point") for name, env_id in (("v1", V1_ID), ("v0", V0_ID))}
        stretch = best_times(
            {name: (vector_runner(env, stretch_actions), args.nav_stretch_steps) for name, env in envs.items()},
            args.nav_repeats,
        )
        srate = {name: n / t for name, t in stretch.items()}
        r_st = srate["v1"] / srate["v0"]
        lines.append(
            f"stretch B={n}, 8 obstacles, env-steps/s: v1 ({kernels_of(envs['v1'])}) {srate['v1']:,.0f}; "
            f"v0 ({kernels_of(envs['v0'])}) {srate['v0']:,.0f}; "
            f"ratio v1 / v0 {r_st:.2f}x {verdict('stretch_vs_v0', r_st)}"
        )
    return lines
