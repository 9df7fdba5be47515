"""Named scenes and the seeded random-scene generator.

The paper's scenes (docs/theory.md, "Figure 1 of the paper", "The gap trap", "Smaller errata") and
``forest``, a large seeded map of thousands of discs for local sensing at scale.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes.io import load_nav_scene
from rantzer_envs.scenes.model import FormationSpec, NavScene, Obstacle, Point
from rantzer_envs.scenes.sampling import draw_scenes
from rantzer_envs.scenes.spatial import DiscGrid

#: Repulsion of the paper's Figure 1 (docs/theory.md, "Figure 1 of the paper"): gives m1 = 0.017,
#: M m1 = 0.051 with radius 0.5.
FIG1_REPULSION = RepulsiveProfile(k_r=0.0024665, c=0.3, d=1.0)


def _fig1(surface_gap: float, name: str) -> NavScene:
    x = 1.0 + surface_gap
    return NavScene(
        goal=(0.0, 3.0),
        start=(0.05, -3.0),
        repulsion=FIG1_REPULSION,
        obstacles=tuple(Obstacle(center=(cx, 0.0), radius=0.5) for cx in (-x, 0.0, x)),
        arena=((-4.0, -4.0), (4.0, 4.0)),
        name=name,
    )


def paper_fig1() -> NavScene:
    """Three discs of radius 0.5 with surface gaps 0.1; trapped at k_a = 0.02, not at 0.2.

    See docs/theory.md, "Figure 1 of the paper".
    """
    return _fig1(0.1, "paper-fig1")


def paper_fig1_narrow() -> NavScene:
    """paper-fig1 with surface gaps 0.02: trapped even at k_a = 10 M m1 (docs/theory.md, "Figure 1 of the paper")."""
    return _fig1(0.02, "paper-fig1-narrow")


def gap_trap() -> NavScene:
    """The counterexample of docs/theory.md, "The gap trap": obstacles at (+-0.6, 0), radius 0.595, goal (0, -2)."""
    return NavScene(
        goal=(0.0, -2.0),
        start=(0.0, 1.0),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle(center=(-0.6, 0.0), radius=0.595), Obstacle(center=(0.6, 0.0), radius=0.595)),
        arena=((-2.0, -3.0), (2.0, 2.0)),
        name="gap-trap",
    )


#: The ``forest`` preset: seed, disc count, arena half side, radii, narrow pairs, start and goal.
FOREST_SEED = 12
FOREST_OBSTACLES = 2500
FOREST_HALF_SIZE = 40.0
FOREST_RADII = (0.2, 0.5)
FOREST_NARROW_PROB = 0.3
FOREST_NARROW_GAPS = (0.02, 0.15)
FOREST_START = (-28.0, -28.0)
FOREST_GOAL = (28.0, 28.0)
#: No point of the forest lies in more than this many repulsion zones (the default ``K`` of RantzerNav-v1).
FOREST_MAX_ACTIVE = 8
#: Minimum surface gap of discs not placed as a narrow pair; start and goal keep ``beta >= d + margin``.
_FOREST_MIN_GAP = 0.01
_FOREST_ENDPOINT_MARGIN = 0.25


def _uniforms(rng: np.random.Generator, block: int = 4096) -> Callable[[], float]:
    """A cheap ``u()`` returning the next uniform ``[0, 1)`` of ``rng`` (drawn ``block`` at a time)."""

    def stream() -> Iterator[float]:
        while True:
            yield from rng.random(block).tolist()

    return stream().__next__


@functools.lru_cache(maxsize=1)
def forest() -> NavScene:
    """A large seeded map: 2500 discs (radius 0.2-0.5) in an 80 x 80 arena, start and goal 79 apart.

    Discs are placed uniformly, except that with probability 0.3 a disc is placed next to an earlier one
    with a narrow surface gap in ``[0.02, 0.15]`` (the gaps that trap the analytic controller,
    docs/theory.md, "The gap trap"); the others keep a surface gap above 0.01. Start ``(-28, -28)`` and goal
    ``(28, 28)`` lie outside every repulsion zone (``beta >= d + 0.25``), and no point lies in more than
    :data:`FOREST_MAX_ACTIVE` zones (each zone overlaps at most 7 others), so the default ``K = 8`` table
    always holds every active obstacle. The repulsion is Figure 1's, the robot a point. Deterministic
    (seed :data:`FOREST_SEED`); built once per process (about 0.2 s) and shared, as scenes are immutable.
    """
    rng = np.random.default_rng(FOREST_SEED)
    d = FIG1_REPULSION.d
    h = FOREST_HALF_SIZE
    r0, r1 = FOREST_RADII
    g0, g1 = FOREST_NARROW_GAPS
    zone_max = math.sqrt(d + r1 * r1)
    grid = DiscGrid(2.0 * zone_max)  # covers disc pairs, zone overlaps and the endpoints' zone test
    centers: list[Point] = []
    radii: list[float] = []
    zones: list[float] = []
    degree: list[int] = []
    limit = FOREST_MAX_ACTIVE - 1
    u = _uniforms(rng)
    while len(centers) < FOREST_OBSTACLES:
        r = r0 + (r1 - r0) * u()
        if centers and u() < FOREST_NARROW_PROB:
            base = min(int(u() * len(centers)), len(centers) - 1)
            angle = 2.0 * math.pi * u()
            dist = radii[base] + r + g0 + (g1 - g0) * u()
            cx = centers[base][0] + dist * math.cos(angle)
            cy = centers[base][1] + dist * math.sin(angle)
        else:
            cx = -h + r + (2.0 * (h - r)) * u()
            cy = -h + r + (2.0 * (h - r)) * u()
        if not (-h + r <= cx <= h - r and -h + r <= cy <= h - r):
            continue
        z = math.sqrt(d + r * r)
        if any(
            (px - cx) ** 2 + (py - cy) ** 2 - r * r < d + _FOREST_ENDPOINT_MARGIN
            for px, py in (FOREST_START, FOREST_GOAL)
        ):
            continue
        near = grid.near(cx, cy)
        touching = []
        ok = True
        for j in near:
            ox, oy = centers[j]
            dist2 = (cx - ox) ** 2 + (cy - oy) ** 2
            gap = r + radii[j] + _FOREST_MIN_GAP
            if dist2 <= gap * gap:
                ok = False
                break
            if dist2 < (z + zones[j]) ** 2:
                touching.append(j)
        if not ok or len(touching) > limit or any(degree[j] >= limit for j in touching):
            continue
        grid.add(len(centers), cx, cy)
        centers.append((cx, cy))
        radii.append(r)
        zones.append(z)
        degree.append(len(touching))
        for j in touching:
            degree[j] += 1
    return NavScene(
        goal=FOREST_GOAL,
        start=FOREST_START,
        repulsion=FIG1_REPULSION,
        obstacles=tuple(Obstacle(center=c, radius=r) for c, r in zip(centers, radii)),
        arena=((-h, -h), (h, h)),
        name="forest",
    )


NAV_PRESETS: dict[str, Callable[[], NavScene]] = {
    "paper-fig1": paper_fig1,
    "paper-fig1-narrow": paper_fig1_narrow,
    "gap-trap": gap_trap,
    "forest": forest,
}


def nav_scene(spec: str | Path | NavScene) -> NavScene:
    """A preset name, a scene file path, or a :class:`NavScene` (returned as is)."""
    if isinstance(spec, NavScene):
        return spec
    if isinstance(spec, str) and spec in NAV_PRESETS:
        return NAV_PRESETS[spec]()
    path = Path(spec)
    if path.suffix.lower() in {".yaml", ".yml", ".json"} or path.exists():
        return load_nav_scene(path)
    raise ValueError(
        f"scene={str(spec)!r}: not a preset ({', '.join(sorted(NAV_PRESETS))}) nor a scene file (.yaml/.yml/.json)"
    )


def _paper_fig2(sensing_range: float, name: str) -> FormationSpec:
    """The corrected square of Fig. 2 (docs/theory.md, "Smaller errata"): side 0.02, ``c_14 = c_23 = [0, 0.02]``.

    The paper gives no robot size or repulsion parameters; we take ``r_a = 0.001`` and let the
    repulsion zone coincide with the sensing disc: ``d = s^2 - 4 r_a^2``, ``c = d / 3``, and
    ``k_r = 0.0425 d^2`` so that bound (11) is about 1 for both sensing radii.
    """
    r_a = 0.001
    d = sensing_range**2 - 4 * r_a**2
    s = 0.02
    return FormationSpec(
        num_robots=4,
        robot_radius=r_a,
        edges=((0, 1), (0, 3), (1, 2), (3, 2)),
        offsets=((-s, 0.0), (0.0, s), (0.0, s), (-s, 0.0)),
        sensing_range=sensing_range,
        repulsion=RepulsiveProfile(k_r=0.0425 * d**2, c=d / 3, d=d),
        start=((0.03, -0.025), (-0.035, -0.02), (-0.025, 0.03), (0.032, 0.027)),
        arena=((-0.05, -0.05), (0.05, 0.05)),
        name=name,
    )


def paper_fig2() -> FormationSpec:
    """Fig. 2, left: the small sensing radius (0.0035)."""
    return _paper_fig2(0.0035, "paper-fig2")


def paper_fig2_wide() -> FormationSpec:
    """Fig. 2, right: the sensing radius 5x larger (0.0175)."""
    return _paper_fig2(5 * 0.0035, "paper-fig2-wide")


def random_scene(
    rng: np.random.Generator,
    *,
    num_obstacles: int = 8,
    arena: tuple[Point, Point] = ((-5.0, -5.0), (5.0, 5.0)),
    radius_range: tuple[float, float] = (0.3, 0.8),
    narrow_gap_prob: float = 0.25,
    narrow_gap_range: tuple[float, float] = (0.02, 0.15),
    repulsion: RepulsiveProfile = FIG1_REPULSION,
    disjoint_zones: bool = False,
    min_start_goal: float = 4.0,
    robot_radius: float = 0.0,
    name: str = "random",
    max_attempts: int = 20,
) -> NavScene:
    """A seeded random scene: ``num_obstacles`` disjoint discs, goal and start clear of every zone.

    With probability ``narrow_gap_prob`` an obstacle is placed next to an earlier one with a surface
    gap drawn from ``narrow_gap_range`` (the gaps that trap the analytic controller: docs/theory.md,
    "The gap trap"). With ``disjoint_zones`` the repulsion zones are pairwise disjoint (no narrow gaps; the theorem of
    docs/theory.md, "What is true").
    ``max_attempts`` whole-scene draws are tried before a ``ValueError`` (the request is too dense).
    Drawn by the envs' own episode sampler (:func:`rantzer_envs.scenes.sampling.draw_scenes`, its module
    docstring states the distribution): goal and start keep 0.25 plus ``robot_radius`` from the walls.
    """
    if num_obstacles < 0:
        raise ValueError(f"num_obstacles={num_obstacles!r}: must be >= 0")
    if not 0.0 <= narrow_gap_prob <= 1.0:
        raise ValueError(f"narrow_gap_prob={narrow_gap_prob!r}: must be in [0, 1]")
    if max_attempts < 1:
        raise ValueError(f"max_attempts={max_attempts!r}: must be >= 1")
    lo = np.array(arena[0], dtype=np.float64)
    hi = np.array(arena[1], dtype=np.float64)
    if not (radius_range[0] > 0 and radius_range[0] <= radius_range[1]):
        raise ValueError(f"radius_range={radius_range!r}: must satisfy 0 < min <= max")
    if not np.all(hi - lo > 2 * radius_range[0]):
        raise ValueError(f"arena={arena!r}: too small for obstacles of radius_range={radius_range!r}")
    # densest packing of equal discs covers pi / sqrt(12) of the plane: beyond that no attempt can succeed
    if num_obstacles * np.pi * radius_range[0] ** 2 > np.pi / np.sqrt(12) * float(np.prod(hi - lo)):
        raise ValueError(
            f"num_obstacles={num_obstacles}: discs of radius >= {radius_range[0]} cannot fit in arena={arena}"
        )
    spec = _PresetScenes(
        num_obstacles, arena, radius_range, narrow_gap_prob, narrow_gap_range, disjoint_zones,
        min_start_goal, robot_radius, repulsion,
    )  # fmt: skip
    try:
        drawn = draw_scenes([rng], spec, attempts=max_attempts)
    except ValueError:
        raise ValueError(
            f"num_obstacles={num_obstacles}: could not place that many obstacles (with goal and start clear of "
            f"every zone) in arena={arena} in {max_attempts} attempts"
        ) from None
    return drawn.scene(0, spec, name)


@dataclass(frozen=True)
class _PresetScenes:
    """The arguments of :func:`random_scene` as a :class:`~rantzer_envs.scenes.sampling.SceneSpec`."""

    num_obstacles: int
    arena: tuple[Point, Point]
    radius_range: tuple[float, float]
    narrow_gap_prob: float
    narrow_gap_range: tuple[float, float]
    disjoint_zones: bool
    min_start_goal: float
    robot_radius: float
    repulsion: RepulsiveProfile
