"""The fast seeded random-scene sampler shared by the single and the batched navigation env.

Both envs draw their random scenes here, from their own ``np_random``, so a batched env row and a single
env seeded alike see the same scenes. Uniforms are drawn from the generator in blocks of
:data:`BLOCK` and consumed as Python floats (rejection sampling on tiny arrays is dominated by numpy call
overhead otherwise); a scene of 8 obstacles costs tens of microseconds.

Scenes with more than :data:`GRID_MIN` obstacles test each candidate only against the placed discs near
it (:class:`~rantzer_envs.scenes.spatial.DiscGrid`), which decides exactly as the full scan does, so the
same seed gives the same scene either way; 2000 obstacles take well under a second. With ``max_active``
(the v1 env passes its ``K``) a disc whose repulsion zone would overlap ``max_active`` others, or push a
neighbour's zone to that many overlaps, is rejected: then no point lies in more than ``max_active`` active
zones, so the ``K``-row table always holds every active obstacle.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from typing import NamedTuple

import numpy as np

from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.scenes.model import NavScene, Obstacle, Point
from rantzer_envs.scenes.placement import ZoneRaster
from rantzer_envs.scenes.spatial import DiscGrid

#: Uniforms drawn from the generator at a time.
BLOCK = 256
#: Goal and start keep this distance from the arena walls.
WALL_MARGIN = 0.25
#: Minimum surface gap of obstacles not placed as a narrow pair.
MIN_GAP = 0.01
#: Scenes with more obstacles than this are placed with a :class:`DiscGrid` (same result, less work).
GRID_MIN = 32
_TWO_PI = 2.0 * math.pi


class Layout(NamedTuple):
    """A sampled scene as plain floats: obstacle centres and radii (not inflated), goal and start."""

    centers: list[Point]
    radii: list[float]
    goal: Point
    start: Point


def _uniform_stream(rng: np.random.Generator) -> Iterator[float]:
    """Uniform ``[0, 1)`` floats from ``rng``, fetched :data:`BLOCK` at a time (a block only when needed)."""
    return itertools.chain.from_iterable(map(lambda _: rng.random(BLOCK).tolist(), itertools.repeat(None)))


def _uniforms(rng: np.random.Generator) -> Callable[[], float]:
    """A cheap ``u()`` drawing the next uniform (a C iterator's ``__next__``: no per-call numpy or frame)."""
    return _uniform_stream(rng).__next__


def _clear(cx: float, cy: float, r: float, centers: list[Point], radii: list[float], spec: RandomScenes) -> bool:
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
    margin: float = WALL_MARGIN,
    tries: int = 500,
    grid: DiscGrid | None = None,
    raster: ZoneRaster | None = None,
) -> Point | None:
    """A uniform point of the arena shrunk by ``margin``, outside every repulsion zone (``beta >= d``).

    ``grid`` (of the centres, cell >= the largest zone radius) limits the test to the nearby obstacles;
    ``raster`` (with ``grid``) rejects points in cells that lie wholly inside a zone without the test.
    """
    x0, y0 = lo[0] + margin, lo[1] + margin
    wx, wy = hi[0] - lo[0] - 2 * margin, hi[1] - lo[1] - 2 * margin
    for _ in range(tries):
        px = x0 + wx * u()
        py = y0 + wy * u()
        if grid is None:
            for (ox, oy), ro in zip(centers, inflated):
                ex = px - ox
                ey = py - oy
                if ex * ex + ey * ey - ro * ro < d:
                    break
            else:
                return (px, py)
            continue
        if raster is not None and raster.inside(px, py):
            continue
        for j in grid.near(px, py):
            ox, oy = centers[j]
            ro = inflated[j]
            ex = px - ox
            ey = py - oy
            if ex * ex + ey * ey - ro * ro < d:
                break
        else:
            return (px, py)
    return None


#: Scenes whose float lists and grid :func:`sample_start` keeps (a batched env resets rows of one scene often).
_SCENE_CACHE: dict[int, tuple[NavScene, list[Point], list[float], DiscGrid | None, ZoneRaster | None]] = {}
#: A zone raster has at most this many cells (its cell grows instead).
RASTER_CELLS = 1 << 22
_SCENE_CACHE_SIZE = 4


def _scene_lists(scene: NavScene) -> tuple[list[Point], list[float], DiscGrid | None, ZoneRaster | None]:
    """The centres and inflated radii of ``scene`` as floats, and for scenes above :data:`GRID_MIN` obstacles
    a grid of the centres (cells of the largest zone radius) and a raster of the cells wholly inside a zone
    (cells of a quarter of the smallest zone radius); cached for the last few scenes."""
    hit = _SCENE_CACHE.get(id(scene))
    if hit is not None and hit[0] is scene:
        return hit[1:]
    centers = [(float(c[0]), float(c[1])) for c in scene.centers]
    inflated = [float(r) for r in scene.inflated_radii]
    grid = raster = None
    if len(centers) > GRID_MIN:
        zones = scene.zone_radii()
        grid = DiscGrid(float(np.max(zones)))
        for j, (x, y) in enumerate(centers):
            grid.add(j, x, y)
        span = np.ptp(scene.centers, axis=0) + 2.0 * float(np.max(zones))
        cell = max(0.25 * float(np.min(zones)), math.sqrt(float(span[0] * span[1]) / RASTER_CELLS))
        raster = ZoneRaster(scene.centers, zones, cell)
    if len(_SCENE_CACHE) >= _SCENE_CACHE_SIZE:
        _SCENE_CACHE.clear()
    _SCENE_CACHE[id(scene)] = (scene, centers, inflated, grid, raster)
    return centers, inflated, grid, raster


def sample_start(
    rng: np.random.Generator, scene: NavScene, arena: tuple[Point, Point], min_start_goal: float = 0.0
) -> Point:
    """A random start for a scene without one: in ``arena``, outside every repulsion zone."""
    u = _uniforms(rng)
    centers, inflated, grid, raster = _scene_lists(scene)
    gx, gy = scene.goal
    margin = WALL_MARGIN + scene.robot_radius
    d = scene.repulsion.d
    for _ in range(200):
        p = free_point(u, arena[0], arena[1], centers, inflated, d, margin, grid=grid, raster=raster)
        if p is not None and math.hypot(p[0] - gx, p[1] - gy) >= min_start_goal:
            return p
    raise ValueError(f"scene {scene.name!r}: no start outside the repulsion zones could be drawn in arena={arena}")


class _Placement:
    """The discs placed so far in one attempt, with the grid and the zone-overlap counts when needed."""

    def __init__(self, spec: RandomScenes, max_active: int | None) -> None:
        self.spec = spec
        self.centers: list[Point] = []
        self.radii: list[float] = []
        rr = spec.robot_radius
        self.d = spec.repulsion.d
        zone = spec.max_zone_radius
        # the overlap rule can only bind when more than max_active obstacles exist
        self.limit = None if max_active is None or spec.num_obstacles <= max_active else max_active - 1
        self.zones: list[float] = []
        self.degree: list[int] = []
        pair = 2.0 * zone if spec.disjoint_zones else 2.0 * (spec.radius_range[1] + rr) + MIN_GAP
        reach = max(pair, zone, 2.0 * zone if self.limit is not None else 0.0)
        big = spec.num_obstacles > GRID_MIN or self.limit is not None
        self.grid = DiscGrid(reach) if big else None

    def clear(self, cx: float, cy: float, r: float) -> tuple[bool, list[int]]:
        """Whether ``(cx, cy, r)`` may be placed, and the discs whose zones its zone overlaps."""
        if self.grid is None:
            return _clear(cx, cy, r, self.centers, self.radii, self.spec), []
        near = self.grid.near(cx, cy)
        centers, radii = self.centers, self.radii
        if not _clear(cx, cy, r, [centers[j] for j in near], [radii[j] for j in near], self.spec):
            return False, []
        if self.limit is None:
            return True, []
        z = math.sqrt(self.d + (r + self.spec.robot_radius) ** 2)
        zones = self.zones
        touching = []
        for j in near:
            ox, oy = centers[j]
            reach = z + zones[j]
            if (cx - ox) ** 2 + (cy - oy) ** 2 < reach * reach:
                touching.append(j)
        if len(touching) > self.limit or any(self.degree[j] >= self.limit for j in touching):
            return False, []
        return True, touching

    def add(self, cx: float, cy: float, r: float, touching: list[int]) -> None:
        k = len(self.centers)
        self.centers.append((cx, cy))
        self.radii.append(r)
        if self.grid is not None:
            self.grid.add(k, cx, cy)
        if self.limit is not None:
            self.zones.append(math.sqrt(self.d + (r + self.spec.robot_radius) ** 2))
            self.degree.append(len(touching))
            for j in touching:
                self.degree[j] += 1


def sample_layout(
    rng: np.random.Generator,
    spec: RandomScenes,
    max_active: int | None = None,
    uniforms: Callable[[], float] | None = None,
) -> Layout:
    """Draw one random scene (disjoint discs in the arena; goal and start outside every repulsion zone).

    ``max_active``: no point may lie in more than that many repulsion zones (None: no limit, version 0).
    ``uniforms``: the uniforms to use instead of fresh blocks of ``rng`` (a stream that starts with a block
    already drawn from ``rng`` and continues with ``rng``'s next blocks gives the same scene).
    """
    u = _uniforms(rng) if uniforms is None else uniforms
    (x0, y0), (x1, y1) = spec.arena
    r0, r1 = spec.radius_range
    g0, g1 = spec.narrow_gap_range
    rr = spec.robot_radius
    d = spec.repulsion.d
    narrow = spec.narrow_gap_prob if not spec.disjoint_zones else 0.0
    for _attempt in range(200):
        placed = _Placement(spec, max_active)
        centers, radii = placed.centers, placed.radii
        # no grid, no zone-overlap rule, no zone-disjointness: the plain gap test
        simple = placed.grid is None and placed.limit is None and not spec.disjoint_zones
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
                if simple:  # _clear inlined (the per-try cost of small scenes)
                    for (ox, oy), ro in zip(centers, radii):
                        reach = r + ro + MIN_GAP
                        ex = cx - ox
                        ey = cy - oy
                        if ex * ex + ey * ey <= reach * reach:
                            break
                    else:
                        centers.append((cx, cy))
                        radii.append(r)
                        break
                    continue
                ok, touching = placed.clear(cx, cy, r)
                if ok:
                    placed.add(cx, cy, r, touching)
                    break
        if len(centers) < spec.num_obstacles:
            continue
        inflated = [r + rr for r in radii]
        margin = WALL_MARGIN + rr
        grid = placed.grid
        goal = free_point(u, (x0, y0), (x1, y1), centers, inflated, d, margin, grid=grid)
        if goal is None:
            continue
        for _try in range(200):
            start = free_point(u, (x0, y0), (x1, y1), centers, inflated, d, margin, grid=grid)
            if start is not None and math.hypot(start[0] - goal[0], start[1] - goal[1]) >= spec.min_start_goal:
                return Layout(centers, radii, goal, start)
    raise ValueError(
        f"num_obstacles={spec.num_obstacles}: could not place that many obstacles in the arena of "
        f"half_size={spec.half_size}"
    )


def layout_scene(layout: Layout, spec: RandomScenes) -> NavScene:
    """The validated :class:`NavScene` of a sampled layout."""
    return NavScene(
        goal=layout.goal,
        start=layout.start,
        repulsion=spec.repulsion,
        obstacles=tuple(Obstacle(center=c, radius=r) for c, r in zip(layout.centers, layout.radii)),
        robot_radius=spec.robot_radius,
        arena=spec.arena,
        name="random",
    )
