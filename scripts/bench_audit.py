#!/usr/bin/env python
"""Time the auditor, side by side in this one process, and print the ratios its speed targets are stated in.

* the safe gain of random 8-obstacle scenes (seeds ``0..scenes-1``) and a basin estimate on ``gap-trap``
  and on random seed 0 (the single-scene figures);
* the full audit (zone index, safe gain, critical points at ``--map-gain``) of random seed 0 (8 obstacles)
  and of grid maps of discs (radius 0.5, spacing 1.7, ``k_r = 0.001, c = 0.3, d = 1``: every neighbour's
  zone overlaps) of ``--map-sizes`` obstacles, with the ratios to the 8-obstacle scene and between
  consecutive maps;
* ``--starts`` basin starts on the largest map against the same number on the 8-obstacle scene, each
  integrated on its own (``merge=False``) and with trajectory merging (given the critical points, as the
  audit gives them);
* the peak resident memory of the process after the maps (``--big N`` then audits an ``N``-obstacle map).

    python scripts/bench_audit.py [--scenes 5] [--starts 10000] [--map-sizes 100 1000] [--big 10000]
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time
from collections.abc import Callable
from functools import partial
from typing import TypeVar

import numpy as np

from rantzer_envs.audit import safe_gain
from rantzer_envs.audit.basins import estimate_basins
from rantzer_envs.audit.critical import find_critical_points
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.audit.spectrum import trap_spectrum
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, Obstacle, gap_trap, random_scene

T = TypeVar("T")

MAP_REPULSION = RepulsiveProfile(k_r=0.001, c=0.3, d=1.0)


def grid_map(count: int, spacing: float = 1.7, radius: float = 0.5) -> NavScene:
    """``count`` discs on a grid as square as ``count`` allows, the goal in the middle of a central cell."""
    nx = max(1, math.isqrt(count))
    while count % nx:
        nx -= 1
    ny = count // nx
    obstacles = tuple(Obstacle((i * spacing, j * spacing), radius) for i in range(nx) for j in range(ny))
    goal = ((nx // 2 - 0.5) * spacing, (ny // 2 - 0.5) * spacing)
    arena = ((-spacing, -spacing), (nx * spacing, ny * spacing))
    return NavScene(goal=goal, repulsion=MAP_REPULSION, obstacles=obstacles, arena=arena, name=f"grid-{nx}x{ny}")


def _timed(fn: Callable[[], T]) -> tuple[T, float, float]:
    """``fn()`` with its wall and CPU seconds."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def full_audit(scene: NavScene, gain: float) -> tuple[float, int, int]:
    """Zone index, safe gain and critical points at ``gain``: ``(safe gain, critical points, spurious minima)``."""
    geo = AuditGeometry.of(scene)
    geo.prefetch((gain,))  # as rantzer audit does: the lens grids are visited once
    sup = trap_spectrum(scene, geometry=geo).sup
    points = find_critical_points(scene, gain, geometry=geo)
    return sup, len(points), sum(p.spurious_minimum for p in points)


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _single_scene_figures(scenes: int, starts: int) -> None:
    if not scenes:
        return
    worst = 0.0
    for seed in range(scenes):
        scene = random_scene(np.random.default_rng(seed), num_obstacles=8)
        value, wall, cpu = _timed(partial(safe_gain, scene))
        worst = max(worst, wall)
        print(f"safe_gain random seed={seed}: {value:.6g}  wall {wall:.3f} s  cpu {cpu:.3f} s")
    print(f"safe_gain worst wall time over {scenes} scenes: {worst:.3f} s (target < 5 s)")
    cases = [("gap-trap", gap_trap()), ("random seed=0", random_scene(np.random.default_rng(0), num_obstacles=8))]
    for name, scene in cases if starts else []:
        k_a = 2 * gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)
        est, wall, cpu = _timed(partial(estimate_basins, scene, k_a, starts, seed=0))
        lo, hi = est.ci
        print(
            f"basins {name} at 2 M m1 = {k_a:.4g}: {starts} starts, trapped {est.fraction:.4f} "
            f"[{lo:.4f}, {hi:.4f}] (stalled {est.stalled}, unfinished {est.unfinished})  "
            f"wall {wall:.3f} s  cpu {cpu:.3f} s (target < 20 s)"
        )


def _map_figures(sizes: list[int], starts: int, gain: float) -> None:
    """Full audits of the 8-obstacle scene and the maps, then basins; ratios of wall and of CPU seconds
    (the CPU ratio is the one that holds on a shared machine)."""
    if not sizes:
        return
    small = random_scene(np.random.default_rng(0), num_obstacles=8)
    (sup, npts, nmin), base, base_cpu = _timed(partial(full_audit, small, gain))
    print(
        f"full audit random seed=0 (8 obstacles) at k_a={gain:g}: safe gain {sup:.6g}, {npts} critical points, "
        f"{nmin} spurious minima  wall {base:.3f} s  cpu {base_cpu:.3f} s"
    )
    seeds = [
        _timed(partial(full_audit, random_scene(np.random.default_rng(n), num_obstacles=8), gain)) for n in range(5)
    ]
    mean_wall = float(np.mean([t[1] for t in seeds]))
    mean_cpu = float(np.mean([t[2] for t in seeds]))
    print(
        f"full audit of random seeds 0..4 (8 obstacles) at k_a={gain:g}: mean wall {mean_wall:.3f} s, "
        f"mean cpu {mean_cpu:.3f} s (" + ", ".join(f"{t[2]:.2f}" for t in seeds) + " s cpu)"
    )
    previous: tuple[int, float, float] | None = None
    for size in sizes:
        scene = grid_map(size)
        (sup, npts, nmin), wall, cpu = _timed(partial(full_audit, scene, gain))
        line = (
            f"full audit {scene.name} ({size} obstacles) at k_a={gain:g}: safe gain {sup:.6g}, {npts} critical "
            f"points, {nmin} spurious minima  wall {wall:.3f} s  cpu {cpu:.3f} s  ratio to 8 obstacles "
            f"{wall / base:.1f}x wall, {cpu / base_cpu:.1f}x cpu"
        )
        line += f"; to the mean of seeds 0..4 {wall / mean_wall:.1f}x wall, {cpu / mean_cpu:.1f}x cpu"
        if previous is not None:
            line += f"; to {previous[0]} obstacles {wall / previous[1]:.1f}x wall, {cpu / previous[2]:.1f}x cpu"
        print(line, flush=True)
        previous = (size, wall, cpu)
    if starts and sizes:
        scene = grid_map(sizes[-1])
        k_small = 2 * gain_bound_single(small.repulsion, small.radii, small.robot_radius)
        # the same arena, goal and starts with only the 8 discs nearest the goal: the same travel, 8 obstacles
        near = np.argsort(np.linalg.norm(scene.centers - np.asarray(scene.goal), axis=1))[:8]
        few = NavScene(
            goal=scene.goal,
            repulsion=scene.repulsion,
            obstacles=tuple(scene.obstacles[i] for i in sorted(near)),
            arena=scene.arena,
            name=f"{scene.name}-8-nearest",
        )
        runs = [
            (f"random seed=0 (8 obstacles) at 2 M m1 = {k_small:.4g}", small, k_small),
            (f"{few.name} (8 obstacles, the map's arena) at k_a={gain:g}", few, gain),
            (f"{scene.name} ({sizes[-1]} obstacles) at k_a={gain:g}", scene, gain),
        ]
        for merge in (False, True):
            times = []
            for name, sc, k in runs:
                geo = AuditGeometry.of(sc)
                # the audit hands its critical points to the basins (found before, not timed here)
                points = find_critical_points(sc, k, geometry=geo) if merge else None
                est, wall, cpu = _timed(
                    partial(estimate_basins, sc, k, starts, seed=0, field=geo.field, merge=merge, critical=points)
                )
                times.append((wall, cpu))
                print(
                    f"basins merge={merge} {name}: {starts} starts, trapped {est.fraction:.4f} (stalled "
                    f"{est.stalled}, unfinished {est.unfinished})  wall {wall:.3f} s  cpu {cpu:.3f} s"
                )
            (w0, c0), (w1, c1), (w2, c2) = times
            print(
                f"basins merge={merge} ratio of the {sizes[-1]}-obstacle map: {w2 / w0:.2f}x wall, {c2 / c0:.2f}x "
                f"cpu to random seed=0; {w2 / w1:.2f}x wall, {c2 / c1:.2f}x cpu to its 8 nearest discs on the same "
                "arena (target 3x)",
                flush=True,
            )
    print(f"peak resident memory after the maps: {peak_rss_mb():.0f} MB", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=5, help="random 8-obstacle scenes (seeds 0..n-1)")
    parser.add_argument("--starts", type=int, default=10_000, help="starts of the basin estimates")
    parser.add_argument("--map-sizes", type=int, nargs="*", default=[100, 1000], help="grid map sizes (obstacles)")
    parser.add_argument("--map-gain", type=float, default=0.2, help="k_a of the map audits")
    parser.add_argument("--big", type=int, default=0, metavar="N", help="then audit an N-obstacle map (0: skip)")
    args = parser.parse_args(argv)
    _single_scene_figures(args.scenes, args.starts)
    _map_figures(args.map_sizes, args.starts, args.map_gain)
    if args.big:
        scene = grid_map(args.big)
        (sup, npts, nmin), wall, cpu = _timed(partial(full_audit, scene, args.map_gain))
        print(
            f"full audit {scene.name} ({args.big} obstacles): safe gain {sup:.6g}, {npts} critical points, "
            f"{nmin} spurious minima  wall {wall:.1f} s  cpu {cpu:.1f} s (target < 300 s)  peak memory "
            f"{peak_rss_mb():.0f} MB"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
