"""Throughput of RantzerNav side by side with its references, ratios printed; optional soak runs.

    python scripts/bench_throughput.py                # navigation: single vs CartPole, batched vs sync
    python scripts/bench_throughput.py --nav-soak     # also the soak: 1e5 single, 1e6 batched env-steps
    python scripts/bench_throughput.py --section all  # navigation and formation (scripts/bench_formation.py)

Timings are the best of ``--nav-repeats`` interleaved rounds, so that other processes on the machine
bias both sides alike. The targets (issue 3): single env <= 3x CartPole-v1's step time (goal 2x), batched
env at B = 1024 >= 30x the env-steps/s of a SyncVectorEnv of 1024 single envs.
"""

from __future__ import annotations

import argparse
import gc
import importlib.util
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np

import rantzer_envs  # noqa: F401  (registers the ids)

NAV_ID = "rantzer_envs:RantzerNav-v0"
SINGLE_TARGET, SINGLE_GOAL, BATCH_TARGET = 3.0, 2.0, 30.0
FORMATION_SCRIPT = Path(__file__).with_name("bench_formation.py")


def add_nav_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the navigation section (prefixed, so they do not clash with the formation ones)."""
    parser.add_argument("--nav-steps", type=int, default=20000, help="timed single-env steps per round")
    parser.add_argument("--nav-batch", type=int, default=1024, help="B of the batched comparison")
    parser.add_argument("--nav-batch-steps", type=int, default=200, help="timed native batched steps per round")
    parser.add_argument("--nav-sync-steps", type=int, default=10, help="timed SyncVectorEnv steps per round")
    parser.add_argument("--nav-repeats", type=int, default=5, help="interleaved rounds; the best is reported")
    parser.add_argument("--nav-soak", action="store_true", help="run the soak after the speed section")
    parser.add_argument("--nav-soak-single", type=int, default=100_000, help="single-env soak steps")
    parser.add_argument("--nav-soak-batched", type=int, default=1_000_000, help="batched soak env-steps")


def rss_bytes() -> int:
    """Resident set size of this process (Linux ``/proc``; ``ru_maxrss`` elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        import resource

        return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def _single_runner(env: gym.Env, actions: Any) -> Callable[[int], None]:
    env.reset(seed=0)

    def run(steps: int) -> None:
        step, reset = env.step, env.reset
        for k in range(steps):
            _, _, terminated, truncated, _ = step(actions[k % len(actions)])
            if terminated or truncated:
                reset()

    return run


def _vector_runner(env: gym.vector.VectorEnv, actions: np.ndarray) -> Callable[[int], None]:
    env.reset(seed=0)

    def run(steps: int) -> None:
        for k in range(steps):
            env.step(actions[k % len(actions)])

    return run


def best_times(runners: dict[str, tuple[Callable[[int], None], int]], repeats: int) -> dict[str, float]:
    """Best seconds per call of each runner over ``repeats`` interleaved rounds (after one warm-up call)."""
    best = {name: float("inf") for name in runners}
    for name, (run, _) in runners.items():
        run(max(1, runners[name][1] // 10))
    for _ in range(repeats):
        for name, (run, steps) in runners.items():
            gc.collect()
            t0 = time.perf_counter()
            run(steps)
            best[name] = min(best[name], (time.perf_counter() - t0) / steps)
    return best


def run_nav_section(args: argparse.Namespace) -> list[str]:
    """Single env vs CartPole-v1 and batched vs SyncVectorEnv; returns the printed lines."""
    rng = np.random.default_rng(0)
    nav = gym.make(NAV_ID)
    cart = gym.make("CartPole-v1")
    nav_actions = list(rng.uniform(-1, 1, (4096, 2)).astype(np.float32))
    cart_actions = rng.integers(0, 2, 4096).tolist()
    single = best_times(
        {
            "nav": (_single_runner(nav, nav_actions), args.nav_steps),
            "cartpole": (_single_runner(cart, cart_actions), args.nav_steps),
        },
        args.nav_repeats,
    )
    ratio = single["nav"] / single["cartpole"]
    b = args.nav_batch
    native = gym.make_vec(NAV_ID, num_envs=b, vectorization_mode="vector_entry_point")
    sync = gym.make_vec(NAV_ID, num_envs=b, vectorization_mode="sync")
    batch_actions = rng.uniform(-1, 1, (64, b, 2)).astype(np.float32)
    batched = best_times(
        {
            "native": (_vector_runner(native, batch_actions), args.nav_batch_steps),
            "sync": (_vector_runner(sync, batch_actions), args.nav_sync_steps),
        },
        args.nav_repeats,
    )
    speedup = batched["sync"] / batched["native"]
    verdict = "goal met" if ratio <= SINGLE_GOAL else ("target met" if ratio <= SINGLE_TARGET else "TARGET MISSED")
    return [
        "== navigation (RantzerNav-v0, random 8-obstacle scenes, random actions) ==",
        f"single env via gymnasium.make: {single['nav'] * 1e6:.2f} us/step; CartPole-v1: "
        f"{single['cartpole'] * 1e6:.2f} us/step; ratio {ratio:.2f}x (target <= {SINGLE_TARGET}x, goal "
        f"<= {SINGLE_GOAL}x: {verdict})",
        f"batched B={b}: native {b / batched['native']:,.0f} env-steps/s "
        f"({batched['native'] * 1e3:.2f} ms/step); "
        f"SyncVectorEnv {b / batched['sync']:,.0f} env-steps/s; speed-up {speedup:.1f}x (target >= "
        f"{BATCH_TARGET}x: {'met' if speedup >= BATCH_TARGET else 'MISSED'})",
    ]


def _soak_actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Random actions mixed with extreme ones: huge, tiny, zero, box corners, far outside the box."""
    a = rng.uniform(-1, 1, shape)
    kind = rng.integers(0, 6, shape[:-1])
    a[kind == 1] *= 1e6
    a[kind == 2] *= 1e-12
    a[kind == 3] = 0.0
    a[kind == 4] = np.sign(a[kind == 4])
    a[kind == 5] *= 37.0
    return a.astype(np.float32)


def soak_single(steps: int, seed: int = 0) -> tuple[list[str], bool]:
    """``steps`` single-env steps with random and extreme actions; checks finiteness and resident memory."""
    env = gym.make(NAV_ID)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    rss = []
    episodes = collisions = 0
    finite = True
    t0 = time.perf_counter()
    block = 10_000
    for start in range(0, steps, block):
        actions = _soak_actions(rng, (min(block, steps - start), 2))
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            if not (np.all(np.isfinite(obs)) and np.isfinite(float(reward)) and np.isfinite(info["clearance"])):
                finite = False
            collisions += info["collision"]
            if terminated or truncated:
                episodes += 1
                env.reset()
        rss.append(rss_bytes())
    elapsed = time.perf_counter() - t0
    return _soak_lines("single", steps, elapsed, episodes, collisions, finite, rss), finite


def soak_batched(env_steps: int, num_envs: int = 1024, seed: int = 0) -> tuple[list[str], bool]:
    """About ``env_steps`` batched env-steps (``num_envs`` at a time) with random and extreme actions."""
    env = gym.make_vec(NAV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point")
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    steps = max(1, -(-env_steps // num_envs))
    rss = []
    episodes = collisions = 0
    finite = True
    t0 = time.perf_counter()
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(_soak_actions(rng, (num_envs, 2)))
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))):
            finite = False
        episodes += int(np.sum(terminated | truncated))
        collisions += int(np.sum(info["collision"]))
        if (k + 1) % max(1, steps // 10) == 0:
            rss.append(rss_bytes())
    elapsed = time.perf_counter() - t0
    return _soak_lines(f"batched B={num_envs}", steps * num_envs, elapsed, episodes, collisions, finite, rss), finite


def _soak_lines(
    label: str, steps: int, elapsed: float, episodes: int, collisions: int, finite: bool, rss: list[int]
) -> list[str]:
    first = rss[min(1, len(rss) - 1)]
    growth = rss[-1] - first
    return [
        f"soak {label}: {steps:,} env-steps in {elapsed:.1f} s, {episodes:,} episodes ended, {collisions:,} "
        f"collisions, {'all finite' if finite else 'NON-FINITE VALUES SEEN'}",
        f"soak {label} memory (RSS): {first / 1e6:.1f} MB after 10-20%, {rss[-1] / 1e6:.1f} MB at end "
        f"(growth {growth / 1e6:+.2f} MB)",
    ]


def load_formation_bench() -> ModuleType:
    """``scripts/bench_formation.py`` (the formation section), imported by path."""
    if not FORMATION_SCRIPT.exists():
        raise SystemExit(f"--section formation: {FORMATION_SCRIPT} not found")
    spec = importlib.util.spec_from_file_location("bench_formation", FORMATION_SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--section", choices=("nav", "formation", "all"), default="nav")
    add_nav_arguments(parser)
    formation = load_formation_bench() if FORMATION_SCRIPT.exists() else None
    if formation is not None:
        formation.add_formation_arguments(parser)
    args = parser.parse_args(argv)
    ok = True
    if args.section in ("nav", "all"):
        for line in run_nav_section(args):
            print(line, flush=True)
        if args.nav_soak:
            for lines, finite in (soak_single(args.nav_soak_single), soak_batched(args.nav_soak_batched)):
                for line in lines:
                    print(line, flush=True)
                ok = ok and finite
    if args.section in ("formation", "all"):
        if formation is None:
            raise SystemExit(f"--section {args.section}: {FORMATION_SCRIPT} not found")
        for line in formation.run_formation_section(args):
            print(line, flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
