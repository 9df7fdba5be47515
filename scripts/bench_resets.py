"""Resets flat in world size: a large random world against the default one, side by side in one process.

    python scripts/bench_resets.py                      # 2000 obstacles (half_size 50) against 8 (default)
    python scripts/bench_resets.py --obstacles 10000 --half-size 112 --resets 50

Two figures of ``RantzerNav-v1`` (the single env, ``gym.make``), each measured on both worlds in turn,
interleaved over ``--repeats`` rounds (the best round counts, so a loaded machine mostly slows both alike):

* **reset**: seeded ``reset()`` of the big world minus that of the 8-obstacle world (target: at most 2 ms
  more), the scene and start drawn by the one episode sampler (``rantzer_envs.scenes.sampling``);
* **random walk**: steps with uniform random actions, auto-resetting on termination or truncation, the cost
  per step of the big world over that of the 8-obstacle world (target: at most 1.5x).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

import rantzer_envs  # noqa: F401  (registers the ids)

ENV_ID = "RantzerNav-v1"
#: Targets of the reset overhead (ms over the small world) and of the random walk's per-step ratio.
RESET_TARGET_MS = 2.0
WALK_TARGET = 1.5


def reset_seconds(env: gym.Env, resets: int, seed: int) -> float:
    """Seconds per seeded reset (``resets`` resets, seeds ``seed, seed + 1, ...``)."""
    t0 = time.perf_counter()
    for k in range(resets):
        env.reset(seed=seed + k)
    return (time.perf_counter() - t0) / resets


def walk_seconds(env: gym.Env, steps: int, seed: int) -> tuple[float, int]:
    """Seconds per step of a random walk with auto-resets, and the episodes it ended."""
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, 2)).astype(np.float32)
    env.reset(seed=seed)
    episodes = 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
            episodes += 1
    return (time.perf_counter() - t0) / steps, episodes


def verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--obstacles", type=int, default=2000, help="obstacles of the big world")
    parser.add_argument("--half-size", type=float, default=50.0, help="half size of the big world's arena")
    parser.add_argument("--resets", type=int, default=200, help="seeded resets per round")
    parser.add_argument("--steps", type=int, default=20_000, help="random-walk steps per round")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds (the best counts)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    for name in ("obstacles", "resets", "steps", "repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')}={getattr(args, name)}: must be >= 1")
    big = {"random_scenes": {"num_obstacles": args.obstacles, "half_size": args.half_size}}
    envs = {"small": gym.make(ENV_ID), "big": gym.make(ENV_ID, **big)}
    for env in envs.values():  # compile and warm up
        env.reset(seed=args.seed)
        env.step(env.action_space.sample())
    resets: dict[str, list[float]] = {name: [] for name in envs}
    walks: dict[str, list[float]] = {name: [] for name in envs}
    episodes = dict.fromkeys(envs, 0)
    for _ in range(args.repeats):
        for name, env in envs.items():
            resets[name].append(reset_seconds(env, args.resets, args.seed))
            per_step, ended = walk_seconds(env, args.steps, args.seed)
            walks[name].append(per_step)
            episodes[name] += ended
    r_small, r_big = min(resets["small"]), min(resets["big"])
    w_small, w_big = min(walks["small"]), min(walks["big"])
    extra_ms = 1e3 * (r_big - r_small)
    ratio = w_big / w_small
    print(f"{ENV_ID}: {args.obstacles} obstacles (half_size {args.half_size}) against 8 (default); best of "
          f"{args.repeats} interleaved rounds")  # fmt: skip
    print(f"  reset: {1e3 * r_small:.3f} ms (8) / {1e3 * r_big:.3f} ms ({args.obstacles}): {extra_ms:+.3f} ms "
          f"(target <= {RESET_TARGET_MS} ms: {verdict(extra_ms <= RESET_TARGET_MS)})")  # fmt: skip
    print(f"  random walk with resets: {1e6 * w_small:.2f} us/step (8, {episodes['small']} episodes) / "
          f"{1e6 * w_big:.2f} us/step ({args.obstacles}, {episodes['big']} episodes): {ratio:.2f}x "
          f"(target <= {WALK_TARGET}x: {verdict(ratio <= WALK_TARGET)})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
