"""Named scenes (THEORY.md 5, 6, 7) and the seeded random-scene generator."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes.io import load_nav_scene
from rantzer_envs.scenes.model import FormationSpec, NavScene, Obstacle, Point

#: Repulsion of the paper's Figure 1 (THEORY 7): gives m1 = 0.017, M m1 = 0.051 with radius 0.5.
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
    """THEORY 7: three discs of radius 0.5 with surface gaps 0.1; trapped at k_a = 0.02, not at 0.2."""
    return _fig1(0.1, "paper-fig1")


def paper_fig1_narrow() -> NavScene:
    """paper-fig1 with surface gaps 0.02: trapped even at k_a = 10 M m1 (THEORY 7)."""
    return _fig1(0.02, "paper-fig1-narrow")


def gap_trap() -> NavScene:
    """THEORY 5's counterexample: obstacles at (+-0.6, 0), radius 0.595, goal (0, -2)."""
    return NavScene(
        goal=(0.0, -2.0),
        start=(0.0, 1.0),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle(center=(-0.6, 0.0), radius=0.595), Obstacle(center=(0.6, 0.0), radius=0.595)),
        arena=((-2.0, -3.0), (2.0, 2.0)),
        name="gap-trap",
    )


NAV_PRESETS: dict[str, Callable[[], NavScene]] = {
    "paper-fig1": paper_fig1,
    "paper-fig1-narrow": paper_fig1_narrow,
    "gap-trap": gap_trap,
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
    """The corrected square of Fig. 2 (THEORY 6): side 0.02, ``c_14 = c_23 = [0, 0.02]``.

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
    gap drawn from ``narrow_gap_range`` (the gaps that trap the analytic controller, THEORY 5). With
    ``disjoint_zones`` the repulsion zones are pairwise disjoint (no narrow gaps; THEORY 5's theorem).
    ``max_attempts`` whole-scene restarts are tried before a ``ValueError`` (the request is too dense).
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
    for _attempt in range(max_attempts):
        centers: list[np.ndarray] = []
        radii: list[float] = []
        for _k in range(num_obstacles):
            for _try in range(200):
                r = float(rng.uniform(*radius_range))
                if centers and not disjoint_zones and rng.uniform() < narrow_gap_prob:
                    base = int(rng.integers(len(centers)))
                    angle = rng.uniform(0, 2 * np.pi)
                    gap = float(rng.uniform(*narrow_gap_range))
                    dist = radii[base] + r + gap
                    c = centers[base] + dist * np.array([np.cos(angle), np.sin(angle)])
                else:
                    c = rng.uniform(lo + r, hi - r)
                if np.any(c - r < lo) or np.any(c + r > hi):
                    continue
                if _clear(c, r, centers, radii, repulsion, robot_radius, disjoint_zones):
                    centers.append(c)
                    radii.append(r)
                    break
            else:
                break  # this obstacle found no room: restart the scene
        if len(centers) < num_obstacles:
            continue
        obstacles = tuple(Obstacle(center=(float(c[0]), float(c[1])), radius=r) for c, r in zip(centers, radii))
        goal = _free_point(rng, lo, hi, centers, radii, repulsion, robot_radius)
        if goal is None:
            continue
        for _try in range(200):
            start = _free_point(rng, lo, hi, centers, radii, repulsion, robot_radius)
            if start is not None and np.hypot(start[0] - goal[0], start[1] - goal[1]) >= min_start_goal:
                return NavScene(
                    goal=goal,
                    start=start,
                    repulsion=repulsion,
                    obstacles=obstacles,
                    robot_radius=robot_radius,
                    arena=arena,
                    name=name,
                )
    raise ValueError(
        f"num_obstacles={num_obstacles}: could not place that many obstacles (with goal and start clear of "
        f"every zone) in arena={arena} in {max_attempts} attempts"
    )


def _clear(
    c: np.ndarray,
    r: float,
    centers: list[np.ndarray],
    radii: list[float],
    repulsion: RepulsiveProfile,
    robot_radius: float,
    disjoint_zones: bool,
) -> bool:
    """True when a disc ``(c, r)`` keeps clear of the placed ones (their zones, with ``disjoint_zones``)."""
    if not centers:
        return True
    dist = np.linalg.norm(np.asarray(centers) - c, axis=1)
    other = np.asarray(radii)
    if disjoint_zones:
        need = repulsion.zone_radius(r + robot_radius) + repulsion.zone_radius(other + robot_radius)
    else:
        need = r + other + 0.01
    return bool(np.all(dist > need))


def _free_point(
    rng: np.random.Generator,
    lo: np.ndarray,
    hi: np.ndarray,
    centers: list[np.ndarray],
    radii: list[float],
    repulsion: RepulsiveProfile,
    robot_radius: float,
) -> Point | None:
    """A point inside the arena (0.25 margin) with ``beta_o >= d`` for every obstacle."""
    cs = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    inflated2 = (np.asarray(radii, dtype=np.float64) + robot_radius) ** 2
    for _try in range(500):
        p = rng.uniform(lo + 0.25, hi - 0.25)
        if np.all(np.sum((p - cs) ** 2, axis=1) - inflated2 >= repulsion.d):
            return (float(p[0]), float(p[1]))
    return None
