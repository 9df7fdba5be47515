"""RantzerNav-v0's own random scenes and starts (frozen): the draws of the first sampler, one by one.

``RantzerNav-v0`` keeps the scenes and starts a seeded reset drew when it was released, so the v0 checkpoints
and ``tests/envs/fixtures/nav_v0_rollouts.npz`` replay unchanged. Uniforms come from the generator in blocks of
:data:`BLOCK`, consumed one at a time by rejection sampling: each disc is tried until it fits (a radius, a
narrow-pair test once a disc exists, then a narrow pair next to an earlier disc or a uniform position), then the
goal is the first free point of the arena shrunk by the wall margin (outside every repulsion zone,
``beta >= d``), the start the next free point at least ``min_start_goal`` from it. Every test is a full scan
of the discs (the first sampler's spatial grids decided exactly as this scan, so they are not kept).
Version 1 draws with the one episode sampler (:mod:`rantzer_envs.scenes.sampling`) instead.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from typing import NamedTuple

import numpy as np

from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.scenes.model import NavScene, Obstacle, Point

#: Uniforms drawn from the generator at a time.
BLOCK = 256
#: Goal and start keep this distance (plus the robot radius) from the arena walls.
WALL_MARGIN = 0.25
#: Minimum surface gap of obstacles not placed as a narrow pair.
MIN_GAP = 0.01
_TWO_PI = 2.0 * math.pi


class Layout(NamedTuple):
    """A drawn scene as plain floats: obstacle centres and radii (not inflated), goal and start."""

    centers: list[Point]
    radii: list[float]
    goal: Point
    start: Point


def uniforms(rng: np.random.Generator) -> Callable[[], float]:
    """``u()``: the next uniform ``[0, 1)`` of ``rng``, fetched :data:`BLOCK` at a time (a block only when needed)."""
    stream: Iterator[float] = itertools.chain.from_iterable(
        map(lambda _: rng.random(BLOCK).tolist(), itertools.repeat(None))
    )
    return stream.__next__


def _clear(cx: float, cy: float, r: float, centers: list[Point], radii: list[float], spec: RandomScenes) -> bool:
    """Whether the disc ``(cx, cy, r)`` keeps the gap (or, ``disjoint_zones``, a disjoint zone) from every disc."""
    if spec.disjoint_zones:
        zone = spec.repulsion.d
        rr = spec.robot_radius
        for (ox, oy), ro in zip(centers, radii):
            reach = math.sqrt(zone + (r + rr) ** 2) + math.sqrt(zone + (ro + rr) ** 2)
            if (cx - ox) ** 2 + (cy - oy) ** 2 <= reach * reach:
                return False
        return True
    for (ox, oy), ro in zip(centers, radii):
        reach = r + ro + MIN_GAP
        ex = cx - ox
        ey = cy - oy
        if ex * ex + ey * ey <= reach * reach:
            return False
    return True


def free_point(
    u: Callable[[], float],
    lo: Point,
    hi: Point,
    centers: list[Point],
    inflated: list[float],
    d: float,
    margin: float,
    tries: int = 500,
) -> Point | None:
    """A uniform point of the arena shrunk by ``margin``, outside every repulsion zone (None after ``tries``)."""
    x0, y0 = lo[0] + margin, lo[1] + margin
    wx, wy = hi[0] - lo[0] - 2 * margin, hi[1] - lo[1] - 2 * margin
    for _ in range(tries):
        px = x0 + wx * u()
        py = y0 + wy * u()
        for (ox, oy), ro in zip(centers, inflated):
            ex = px - ox
            ey = py - oy
            if ex * ex + ey * ey - ro * ro < d:
                break
        else:
            return (px, py)
    return None


def sample_start(rng: np.random.Generator, scene: NavScene, arena: tuple[Point, Point]) -> Point:
    """A random start for a scene without one: in ``arena``, outside every repulsion zone."""
    u = uniforms(rng)
    centers = [(float(c[0]), float(c[1])) for c in scene.centers]
    inflated = [float(r) for r in scene.inflated_radii]
    margin = WALL_MARGIN + scene.robot_radius
    for _ in range(200):
        p = free_point(u, arena[0], arena[1], centers, inflated, scene.repulsion.d, margin)
        if p is not None:
            return p
    raise ValueError(f"scene {scene.name!r}: no start outside the repulsion zones could be drawn in arena={arena}")


def sample_layout(rng: np.random.Generator, spec: RandomScenes) -> Layout:
    """Draw one random scene (disjoint discs in the arena; goal and start outside every repulsion zone)."""
    u = uniforms(rng)
    (x0, y0), (x1, y1) = spec.arena
    r0, r1 = spec.radius_range
    g0, g1 = spec.narrow_gap_range
    rr = spec.robot_radius
    d = spec.repulsion.d
    narrow = spec.narrow_gap_prob if not spec.disjoint_zones else 0.0
    for _attempt in range(200):
        centers: list[Point] = []
        radii: list[float] = []
        for _k in range(spec.num_obstacles):
            for _try in range(200):
                r = r0 + (r1 - r0) * u()
                if centers and u() < narrow:
                    base = min(int(u() * len(centers)), len(centers) - 1)
                    angle = _TWO_PI * u()
                    dist = radii[base] + r + g0 + (g1 - g0) * u()
                    cx = centers[base][0] + dist * math.cos(angle)
                    cy = centers[base][1] + dist * math.sin(angle)
                else:
                    cx = x0 + r + (x1 - x0 - 2 * r) * u()
                    cy = y0 + r + (y1 - y0 - 2 * r) * u()
                if cx - r < x0 or cx + r > x1 or cy - r < y0 or cy + r > y1:
                    continue
                if _clear(cx, cy, r, centers, radii, spec):
                    centers.append((cx, cy))
                    radii.append(r)
                    break
        if len(centers) < spec.num_obstacles:
            continue
        inflated = [r + rr for r in radii]
        margin = WALL_MARGIN + rr
        goal = free_point(u, (x0, y0), (x1, y1), centers, inflated, d, margin)
        if goal is None:
            continue
        for _try in range(200):
            start = free_point(u, (x0, y0), (x1, y1), centers, inflated, d, margin)
            if start is not None and math.hypot(start[0] - goal[0], start[1] - goal[1]) >= spec.min_start_goal:
                return Layout(centers, radii, goal, start)
    raise ValueError(
        f"num_obstacles={spec.num_obstacles}: could not place that many obstacles in the arena of "
        f"half_size={spec.half_size}"
    )


def layout_scene(layout: Layout, spec: RandomScenes) -> NavScene:
    """The validated :class:`NavScene` of a drawn layout."""
    return NavScene(
        goal=layout.goal,
        start=layout.start,
        repulsion=spec.repulsion,
        obstacles=tuple(Obstacle(center=c, radius=r) for c, r in zip(layout.centers, layout.radii)),
        robot_radius=spec.robot_radius,
        arena=spec.arena,
        name="random",
    )
