"""Scene checks shared by the single and the batched navigation env: arena, sensing range, K, start."""

from __future__ import annotations

import math

from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.scenes.model import NavScene, Point, as_point

Arena = tuple[Point, Point]


def scene_arena(scene: NavScene, margin: float) -> Arena:
    """The scene's arena, or the bounding box of goal, start and obstacles grown by ``margin``."""
    if scene.arena is not None:
        return scene.arena
    xs = [scene.goal[0]]
    ys = [scene.goal[1]]
    if scene.start is not None:
        xs.append(scene.start[0])
        ys.append(scene.start[1])
    for (cx, cy), r in zip(scene.centers.tolist(), scene.inflated_radii.tolist()):
        xs += [cx - r, cx + r]
        ys += [cy - r, cy + r]
    return ((min(xs) - margin, min(ys) - margin), (max(xs) + margin, max(ys) + margin))


def arena_span(arena: Arena) -> float:
    """The largest side of an arena (bounds the goal-relative observation)."""
    return max(arena[1][0] - arena[0][0], arena[1][1] - arena[0][1])


def required_sensing_range(scene: NavScene) -> float:
    """``max_o sqrt(d + R_o^2)``: the centre distance covering every active repulsion zone (THEORY 2)."""
    if not scene.obstacles:
        return 0.0
    return float(max(scene.zone_radii()))


def check_scene(scene: NavScene, config: NavConfig, sensing_range: float, position_bound: float) -> Arena:
    """Validate a scene against a built env (its K, sensing range and observation bound); return its arena."""
    m = len(scene.obstacles)
    if config.observation_mode == "table" and m > config.max_obstacles:
        raise ValueError(
            f"max_obstacles={config.max_obstacles}: scene {scene.name!r} has {m} obstacles; the obstacle "
            f"table would be truncated (set max_obstacles >= {m})"
        )
    need = required_sensing_range(scene)
    if sensing_range < need:
        raise ValueError(
            f"sensing_range={sensing_range!r}: must be >= max_o sqrt(d + R_o^2) = {need:.6g} for scene "
            f"{scene.name!r}, or an active repulsion zone would not be sensed (THEORY 2)"
        )
    arena = scene_arena(scene, config.arena_margin)
    span = arena_span(arena)
    if span > position_bound:
        raise ValueError(
            f"scene={scene.name!r}: arena side {span:.6g} exceeds the observation bound {position_bound:.6g} "
            "fixed when the env was built; build the env with this scene instead"
        )
    return arena


def start_clearance(x: float, y: float, scene: NavScene, arena: Arena) -> float:
    """Distance from the robot disc at ``(x, y)`` to the nearest obstacle or wall (``<= 0``: overlapping)."""
    rho = scene.robot_radius
    clear = min(x - arena[0][0], arena[1][0] - x, y - arena[0][1], arena[1][1] - y) - rho
    for (cx, cy), r in zip(scene.centers.tolist(), scene.inflated_radii.tolist()):
        clear = min(clear, math.sqrt((cx - x) ** 2 + (cy - y) ** 2) - r)
    return clear


def check_start(start: object, scene: NavScene, arena: Arena, name: str = "start") -> Point:
    """A start point whose robot disc is clear of every obstacle and wall, or ``ValueError``."""
    p = as_point(start, name)
    clear = start_clearance(p[0], p[1], scene, arena)
    if clear <= 0.0:
        raise ValueError(
            f"{name}={list(p)}: the robot disc overlaps an obstacle or wall of scene {scene.name!r} "
            f"(clearance {clear:.6g}); it must start in free space"
        )
    return p
