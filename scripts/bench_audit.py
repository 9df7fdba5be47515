#!/usr/bin/env python
"""Time the auditor (speed target): the safe gain of random 8-obstacle scenes and a
10,000-start basin estimate. Prints seconds (wall and CPU); everything runs in this one process.

    python scripts/bench_audit.py [--scenes 5] [--starts 10000]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from functools import partial
from typing import TypeVar

import numpy as np

from rantzer_envs.audit import safe_gain
from rantzer_envs.audit.basins import estimate_basins
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.scenes import gap_trap, random_scene

T = TypeVar("T")


def _timed(fn: Callable[[], T]) -> tuple[T, float, float]:
    """``fn()`` with its wall and CPU seconds."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=5, help="random 8-obstacle scenes (seeds 0..n-1)")
    parser.add_argument("--starts", type=int, default=10_000, help="starts of the basin estimate")
    args = parser.parse_args(argv)
    worst = 0.0
    for seed in range(args.scenes):
        scene = random_scene(np.random.default_rng(seed), num_obstacles=8)
        value, wall, cpu = _timed(partial(safe_gain, scene))
        worst = max(worst, wall)
        print(f"safe_gain random seed={seed}: {value:.6g}  wall {wall:.3f} s  cpu {cpu:.3f} s")
    print(f"safe_gain worst wall time over {args.scenes} scenes: {worst:.3f} s (target < 5 s)")
    cases = [("gap-trap", gap_trap()), ("random seed=0", random_scene(np.random.default_rng(0), num_obstacles=8))]
    for name, scene in cases:
        k_a = 2 * gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)
        est, wall, cpu = _timed(partial(estimate_basins, scene, k_a, args.starts, seed=0))
        lo, hi = est.ci
        print(
            f"basins {name} at 2 M m1 = {k_a:.4g}: {args.starts} starts, trapped {est.fraction:.4f} "
            f"[{lo:.4f}, {hi:.4f}] (stalled {est.stalled}, unfinished {est.unfinished})  "
            f"wall {wall:.3f} s  cpu {cpu:.3f} s (target < 20 s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
