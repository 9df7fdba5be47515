"""Scene checks and construction steps shared by the single and the batched navigation env.

Arena, sensing range, ``K`` (version 0: every obstacle; version 1: the overlap of active zones), start, layout,
and the arguments of a reset.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.nav.config import NavConfig, RandomScenes
from rantzer_envs.scenes.model import NavScene, Point, as_point
from rantzer_envs.validation import is_int
from rantzer_envs.world.scalar import SCALAR
from rantzer_envs.world.walls import wall_clearance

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
    """``max_o sqrt(d + R_o^2)``: the centre distance covering every active repulsion zone.

    See docs/theory.md, "The repulsive profile".
    """
    if not scene.obstacles:
        return 0.0
    return float(max(scene.zone_radii()))


def check_scene(scene: NavScene, config: NavConfig, sensing_range: float, position_bound: float) -> Arena:
    """Validate a scene against a built env (its K, sensing range and observation bound); return its arena."""
    m = len(scene.obstacles)
    if config.version == 0 and config.observation_mode == "table" and m > config.max_obstacles:
        raise ValueError(
            f"max_obstacles={config.max_obstacles}: scene {scene.name!r} has {m} obstacles; the obstacle "
            f"table would be truncated (set max_obstacles >= {m})"
        )
    need = required_sensing_range(scene)
    if sensing_range < need:
        raise ValueError(
            f"sensing_range={sensing_range!r}: must be >= max_o sqrt(d + R_o^2) = {need:.6g} for scene "
            f"{scene.name!r}, or an active repulsion zone would not be sensed "
            "(see docs/theory.md, 'The repulsive profile')"
        )
    if config.version >= 1 and config.observation_mode == "table":
        check_zone_depth(scene, config.max_obstacles)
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
    (x0, y0), (x1, y1) = arena
    clear = wall_clearance(x, y, x0, y0, x1, y1, rho, SCALAR)
    if scene.obstacles:
        c = scene.centers
        surface = np.sqrt((c[:, 0] - x) ** 2 + (c[:, 1] - y) ** 2) - scene.inflated_radii
        clear = min(clear, float(surface.min()))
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


def check_zone_depth(scene: NavScene, k: int) -> None:
    """Version 1: no point may lie in more than ``K`` active repulsion zones (``beta_o < d``), or the table
    could not hold every active obstacle there; ``ValueError`` naming ``max_obstacles``, the count and where.

    The deepest point of an arrangement of open discs lies near a centre or a pairwise boundary crossing;
    only zones with more than ``K - 1`` overlapping neighbours are examined (a zone's depth is at most one
    plus its neighbour count), through a grid over the zones, so a large scene costs ``O(M)``.
    """
    m = len(scene.obstacles)
    if m <= k:
        return
    c = scene.centers
    z = scene.zone_radii()
    cell = 2.0 * float(z.max())
    keys = np.floor(c / cell).astype(np.int64)
    buckets: dict[tuple[int, int], list[int]] = {}
    for i, (a, b) in enumerate(keys.tolist()):
        buckets.setdefault((a, b), []).append(i)
    for i, (a, b) in enumerate(keys.tolist()):
        near = [j for da in (-1, 0, 1) for db in (-1, 0, 1) for j in buckets.get((a + da, b + db), ())]
        nb = np.asarray(near, dtype=np.int64)
        nb = nb[np.hypot(*(c[nb] - c[i]).T) < z[nb] + z[i]]
        if nb.size <= k:
            continue
        pts = [c[i]]
        for j in nb.tolist():
            if j == i:
                continue
            pts += _crossings(c[i], float(z[i]), c[j], float(z[j]))
        p = np.asarray(pts)
        d2 = ((p[:, None, :] - c[nb][None, :, :]) ** 2).sum(axis=2)
        depth = (d2 < (z[nb] * z[nb])[None, :]).sum(axis=1)
        worst = int(np.argmax(depth))
        if depth[worst] > k:
            x, y = (float(v) for v in p[worst])
            raise ValueError(
                f"max_obstacles={k}: {int(depth[worst])} active repulsion zones of scene {scene.name!r} overlap "
                f"at ({x:.6g}, {y:.6g}); every active obstacle must fit in the table, so set "
                f"max_obstacles >= {int(depth[worst])}"
            )


def _crossings(ci: np.ndarray, zi: float, cj: np.ndarray, zj: float) -> list[np.ndarray]:
    """Points just inside both discs near the crossings of their boundaries (empty if they do not cross)."""
    v = cj - ci
    dist = float(np.hypot(*v))
    if dist <= abs(zi - zj) or dist >= zi + zj or dist == 0.0:
        return []
    a = (dist * dist + zi * zi - zj * zj) / (2.0 * dist)
    h = math.sqrt(max(zi * zi - a * a, 0.0))
    u = v / dist
    base = ci + a * u
    w = np.array([-u[1], u[0]])
    if h == 0.0:
        return []
    # nudged along the chord towards its midpoint, strictly inside both open discs
    eps = min(1e-9 * (zi + zj), 0.5 * h)
    return [base + (h - eps) * w, base - (h - eps) * w]


# -- env construction shared by the single and the batched env ---------------------------------------------
def resolve_sensing(config: NavConfig, scene: NavScene | None) -> tuple[float, float]:
    """``(sensing_range, position_bound)`` for a fixed scene or for the random scenes of ``config``."""
    if scene is None:
        need = config.random_scenes.max_zone_radius
        bound = 2.0 * config.random_scenes.half_size
        where = "the random scenes"
    else:
        need = required_sensing_range(scene)
        bound = arena_span(scene_arena(scene, config.arena_margin))
        where = f"scene {scene.name!r}"
    if config.sensing_range is None:
        return need + config.sensing_margin, bound
    if config.sensing_range < need:
        raise ValueError(
            f"sensing_range={config.sensing_range!r}: must be >= max_o sqrt(d + R_o^2) = {need:.6g} "
            f"for {where}, or an active repulsion zone would not be sensed "
            "(see docs/theory.md, 'The repulsive profile')"
        )
    return config.sensing_range, bound


def validate_scene_kwargs(config: NavConfig, scene: NavScene | None) -> None:
    """Random-scene parameters with a fixed scene, or (version 0) too small a K for random scenes, are errors."""
    if scene is not None and config.random_scenes != RandomScenes():
        raise ValueError("random_scenes: only used with scene=None (random scenes); remove it or the scene")
    if scene is None and config.observation_mode == "table" and config.version == 0:
        n = config.random_scenes.num_obstacles
        if n > config.max_obstacles:
            raise ValueError(
                f"max_obstacles={config.max_obstacles}: must be >= random_scenes.num_obstacles={n}, "
                "or the obstacle table would be truncated"
            )


def check_random_scenes(config: NavConfig, sensing_range: float, position_bound: float) -> None:
    """Switching a built env to random scenes: its K, sensing range and observation bound must fit them."""
    validate_scene_kwargs(config, None)
    spec = config.random_scenes
    if spec.max_zone_radius > sensing_range:
        raise ValueError(
            f"sensing_range={sensing_range!r}: too small for random scenes (must be >= max_o sqrt(d + R_o^2) "
            f"= {spec.max_zone_radius:.6g})"
        )
    if 2.0 * spec.half_size > position_bound:
        raise ValueError(
            f"scene=None: random arenas of side {2.0 * spec.half_size:.6g} exceed the observation bound "
            f"{position_bound:.6g} fixed when the env was built; build the env with scene=None instead"
        )


def check_episodes(
    value: object,
    rows: Any,
    fixed: NavScene | None,
    config: NavConfig,
    arena_of: Callable[[NavScene], Arena],
) -> list[NavScene]:
    """``reset(options={"episodes": ...})`` of a batched env: one :class:`NavScene` with a start per reset row
    (``rows``), each a scene of ``config.random_scenes`` (random scenes; checked by ``arena_of``, the env's
    :func:`check_scene`) or the env's ``fixed`` scene with a start; returned as a list."""
    if not isinstance(value, (list, tuple)) or len(value) != len(rows):
        raise ValueError(
            f"options['episodes']: must be a list of {len(rows)} scenes (one per reset row), got {value!r}"
        )
    spec = config.random_scenes
    out: list[NavScene] = []
    for k, scene in enumerate(value):
        where = f"options['episodes'][{k}]"
        if not isinstance(scene, NavScene) or scene.start is None:
            raise ValueError(f"{where}: must be a NavScene with a start, got {scene!r}")
        if fixed is not None:
            if scene.with_start(fixed.start) != fixed:
                raise ValueError(
                    f"{where}: must be the env's scene {fixed.name!r} with a start (or reset with 'scene')"
                )
        else:
            same = (len(scene.obstacles), scene.robot_radius, scene.arena, scene.repulsion)
            if same != (spec.num_obstacles, spec.robot_radius, spec.arena, spec.repulsion):
                raise ValueError(
                    f"{where}: must be a scene of random_scenes ({spec.num_obstacles} obstacles, robot_radius="
                    f"{spec.robot_radius}, arena={spec.arena}, its repulsion), got {scene.name!r}"
                )
            check_start(scene.start, scene, arena_of(scene), f"{where}.start")
        out.append(scene)
    return out


def check_reset_options(options: object, allowed: tuple[str, ...]) -> dict[str, Any]:
    """The ``options`` of a reset as a dict (None: empty); a ``ValueError`` for a non-dict or an unknown key."""
    options = {} if options is None else options
    if not isinstance(options, dict):
        raise ValueError(f"options={options!r}: must be a dict or None")
    unknown = sorted(set(map(str, options)) - set(allowed))
    if unknown:
        raise ValueError(f"options: unknown key(s) {unknown}; allowed keys are {list(allowed)}")
    return options


def batched_reset_request(
    seed: object, options: object, allowed: tuple[str, ...], n: int, started: bool
) -> tuple[list[int | None], dict[str, Any], NDArray[np.intp]]:
    """A batched env's ``reset(seed, options)`` checked: the seed of each of the ``n`` rows (an int ``s`` seeds
    row ``i`` with ``s + i``; None keeps a row's generator), the options, and the rows to reset
    (``options["reset_mask"]``: a bool array of shape ``(n,)``, every row at the first reset; else all)."""
    if seed is None:
        seeds: list[int | None] = [None] * n
    elif is_int(seed):
        seeds = [int(seed) + i for i in range(n)]  # type: ignore[call-overload]
    elif isinstance(seed, (list, tuple)) and len(seed) == n:
        seeds = list(seed)
    else:
        raise ValueError(f"seed={seed!r}: must be None, an int or a list of {n} seeds")
    opts = check_reset_options(options, allowed)
    rows = np.arange(n)
    if "reset_mask" in opts:
        mask = np.asarray(opts["reset_mask"])
        if mask.dtype != np.bool_ or mask.shape != (n,):
            raise ValueError(f"options['reset_mask']: must be a bool array of shape ({n},), got {mask!r}")
        if "scene" in opts:
            raise ValueError("options: 'scene' switches every row and cannot be combined with 'reset_mask'")
        if not started and not mask.all():
            raise ValueError("options['reset_mask']: the first reset must reset every row")
        rows = np.flatnonzero(mask)
    return seeds, opts, rows
