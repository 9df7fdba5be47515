"""The episodes of ``formation_v1``: shape, obstacles, goal and start of each reset, drawn from one generator.

An episode is drawn from its generator in a fixed order, so that an engine row and a parallel env given the
same generator play the same episode: (1) with ``shape="random"`` the seed of a new random connected shape
(:func:`~rantzer_envs.scenes.formations.random_formation`); (2) with a random obstacle field its discs, by the
navigation env's sampler (:func:`~rantzer_envs.scenes.sampling.draw_scenes`, with ``max_active = K_o`` so that
no point lies in more repulsion zones than the observation has obstacle rows; its goal and start points are
not used); (3) for ``task="goal"`` the goal ``q*``: the first of rounds of uniform points of the arena
(shrunk by the shape's radius, the robot radius and :data:`~rantzer_envs.scenes.sampling.WALL_MARGIN` ``L``) whose
slots ``q* + c_i`` all lie outside every repulsion zone; (4) the start: uniform positions clear of every
obstacle's zone and at least the robots' zone radius ``sqrt(d + 4 r_a^2)`` apart (redrawing the robots of
each violation, as ``formation_v0``), in the whole arena (``task="shape"``) or in a box around a start centroid
at least ``min_start_goal`` from ``q*`` (``task="goal"``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple, cast

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.formation import obstacle_betas
from rantzer_envs.envs.formation.physics import BRUTE_FORCE_MAX, all_pairs, candidate_pairs
from rantzer_envs.envs.formation.v1.config import FormationV1Config
from rantzer_envs.envs.nav.scene_checks import check_zone_depth
from rantzer_envs.scenes.formations import GENERIC_REPULSION, ROBOT_RADIUS, ZONE_RADIUS, random_formation
from rantzer_envs.scenes.model import FormationSpec, NavScene
from rantzer_envs.scenes.sampling import POINT_ROUNDS, POINTS, WALL_MARGIN, FreeSpace, draw_scenes, shrunk_box
from rantzer_envs.scenes.spatial import close_pairs

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Rounds of the start search (each redraws the robots of every violation) before a new start centroid.
START_ROUNDS = 200
#: Start centroids tried before a ``ValueError``.
START_CENTROIDS = 20


class Episode(NamedTuple):
    """One episode: the shape and its graph, the obstacles, the goal and the start.

    Attributes
    ----------
    desired : (N, 2)
        The centred desired shape ``c_i`` (``c_i - c_j = c_ij``).
    neighbours, offset, valid : (N, D), (N, D, 2), (N, D)
        The neighbour table padded to ``D`` (padded slots point at the robot itself with offset 0).
    degrees : (N,)
        ``|N_i|``.
    centers, radii : (M, 2), (M,)
        Obstacle centres and radii (not inflated).
    goal : (2,)
        ``q*`` (zeros for ``task="shape"``).
    start : (N, 2)
    """

    desired: FloatArray
    neighbours: IntArray
    offset: FloatArray
    valid: NDArray[np.bool_]
    degrees: IntArray
    centers: FloatArray
    radii: FloatArray
    goal: FloatArray
    start: FloatArray


def padded_table(spec: FormationSpec, width: int) -> tuple[IntArray, FloatArray, NDArray[np.bool_]]:
    """The neighbour table of ``spec`` padded to ``width`` slots, padded slots pointing at the robot itself."""
    t = spec.table
    n, d = t.index.shape
    if d > width:
        raise ValueError(
            f"max_degree={width}: the shape {spec.name!r} has a robot of degree {d}; raise max_degree to at least {d}"
        )
    index = np.repeat(np.arange(n, dtype=np.int64)[:, None], width, axis=1)
    offset = np.zeros((n, width, 2))
    valid = np.zeros((n, width), dtype=bool)
    index[:, :d] = np.where(t.valid, t.index, index[:, :d])
    offset[:, :d] = np.where(t.valid[..., None], t.offset, 0.0)
    valid[:, :d] = t.valid
    return index, offset, valid


class EpisodeSampler:
    """Draws the episodes of a :class:`~rantzer_envs.envs.formation.v1.config.FormationV1Config` (module docstring)."""

    def __init__(self, config: FormationV1Config) -> None:
        self.config = config
        spec = config.spec
        self.spec = spec
        if config.shape == "random" and not (
            spec.robot_radius == ROBOT_RADIUS
            and spec.repulsion == GENERIC_REPULSION
            and spec.sensing_range == ZONE_RADIUS
        ):
            raise ValueError(
                f"shape='random': draws shapes at the generic presets' scale (robot radius {ROBOT_RADIUS}, zone "
                f"{ZONE_RADIUS}); the formation {spec.name!r} has another scale: use a generic preset"
            )
        self._brute = all_pairs(spec.num_robots) if spec.num_robots <= BRUTE_FORCE_MAX else None
        self._fixed_table = None if config.shape == "random" else padded_table(spec, config.max_degree)
        self.scenes = None if config.random_field is None else config.random_field.scenes(spec)
        scene = config.scene
        self._centers = np.zeros((0, 2)) if scene is None else np.array(scene.centers)
        self._radii = np.zeros(0) if scene is None else np.array(scene.radii)
        r_a = spec.robot_radius
        self.arena = config.arena
        self._d = float(spec.repulsion.d)
        self._fixed_space = FreeSpace(self._centers, self._radii + r_a, self._d, self._box(r_a))
        if scene is not None:  # as RantzerNav-v1: no point may lie in more active zones than the table has rows
            check_zone_depth(
                cast(NavScene, _Zones(self._centers, self._radii + r_a, spec.repulsion.d, scene.name)),
                config.max_obstacles,
            )
        if config.random_field is not None and config.goal is not None:
            raise ValueError("goal: a fixed goal needs a fixed scene (scene=...) or no obstacles, not a random field")
        if config.goal is not None:
            self._check_goal(np.asarray(config.goal, dtype=np.float64), spec.desired, "goal")
        if self.use_spec_start:
            assert spec.start is not None
            self._check_start(np.array(spec.start, dtype=np.float64))

    # -- checks of fixed parts --------------------------------------------------------------------------------
    @property
    def use_spec_start(self) -> bool:
        cfg = self.config
        if cfg.start == "spec":
            return True
        return (
            cfg.start == "auto"
            and self.spec.start is not None
            and cfg.shape == "fixed"
            and cfg.task == "shape"
            and cfg.random_field is None
        )

    def _box(self, margin: float) -> tuple[float, float, float, float]:
        x0, y0, wx, wy = shrunk_box(self.arena, margin)
        if wx <= 0 or wy <= 0:
            raise ValueError(f"arena={self.arena}: too small for the formation (margin {margin:.6g})")
        return x0, y0, wx, wy

    def _check_goal(self, goal: FloatArray, desired: FloatArray, name: str) -> None:
        """``ValueError`` naming ``name`` when a goal slot ``q* + c_i`` is outside the arena (shrunk by the robot
        radius) or inside an obstacle's repulsion zone."""
        slots = goal + desired
        r_a = self.spec.robot_radius
        (x0, y0), (x1, y1) = self.arena
        out = (slots[:, 0] - r_a < x0) | (slots[:, 0] + r_a > x1) | (slots[:, 1] - r_a < y0) | (slots[:, 1] + r_a > y1)
        if out.any():
            i = int(np.argmax(out))
            raise ValueError(
                f"{name}={goal.tolist()}: the goal slot q* + c_{i} = {slots[i].round(6).tolist()} of robot {i} lies "
                f"outside arena={self.arena} (shrunk by the robot radius); every goal slot must be inside"
            )
        self._check_clear(slots, name, "goal slot", self._d)

    def _check_clear(self, pts: FloatArray, name: str, what: str, d: float) -> None:
        if not self._centers.size:
            return
        beta = obstacle_betas(pts, self._centers, self._radii + self.spec.robot_radius)
        bad = np.argwhere(beta < d)
        if bad.size:
            i, o = (int(v) for v in bad[0])
            where = "inside" if beta[i, o] <= 0 else "inside the repulsion zone of"
            raise ValueError(
                f"{name}: the {what} of robot {i} at {pts[i].round(6).tolist()} lies {where} obstacle {o} "
                f"(beta={beta[i, o]:.6g}{' <= 0' if beta[i, o] <= 0 else f' < d={d:.6g}'}); it must be clear of it"
            )

    def _check_start(self, start: FloatArray) -> None:
        r_a = self.spec.robot_radius
        (x0, y0), (x1, y1) = self.arena
        out = (
            (start[:, 0] - r_a <= x0)
            | (start[:, 0] + r_a >= x1)
            | (start[:, 1] - r_a <= y0)
            | (start[:, 1] + r_a >= y1)
        )
        if out.any():
            i = int(np.argmax(out))
            raise ValueError(f"start: robot {i} at {start[i].tolist()} is not inside arena={self.arena}")
        self._check_clear(start, "start", "start position", 0.0)

    # -- drawing ------------------------------------------------------------------------------------------------
    def draw(self, rngs: Sequence[np.random.Generator], options: dict[str, Any] | None = None) -> list[Episode]:
        """One episode per generator (module docstring). ``options`` (one row only): ``"start"`` ``(N, 2)``
        and ``"goal"`` ``(2,)`` replace the drawn ones (validated)."""
        cfg = self.config
        shapes: list[FormationSpec] = []
        for rng in rngs:
            if cfg.shape == "random":
                shapes.append(random_formation(self.spec.num_robots, int(rng.integers(0, 2**31 - 1))))
            else:
                shapes.append(self.spec)
        if self.scenes is not None:
            drawn = draw_scenes(rngs, self.scenes, max_active=cfg.max_obstacles)
            fields = [(np.stack([drawn.cx[i], drawn.cy[i]], axis=1), drawn.radius[i].copy()) for i in range(len(rngs))]
        else:
            fields = [(self._centers, self._radii)] * len(rngs)
        return [self._finish(rng, shape, c, r, options) for rng, shape, (c, r) in zip(rngs, shapes, fields)]

    def _finish(
        self,
        rng: np.random.Generator,
        shape: FormationSpec,
        centers: FloatArray,
        radii: FloatArray,
        options: dict[str, Any] | None,
    ) -> Episode:
        cfg = self.config
        r_a = self.spec.robot_radius
        table = self._fixed_table if self._fixed_table is not None else padded_table(shape, cfg.max_degree)
        desired = np.array(shape.desired)
        space = self._fixed_space if self.scenes is None else FreeSpace(centers, radii + r_a, self._d, self._box(r_a))
        opts = options or {}
        goal = np.zeros(2)
        if cfg.task == "goal":
            if "goal" in opts:
                goal = _point(opts["goal"], "options['goal']")
                self._check_goal(goal, desired, "options['goal']")
            elif cfg.goal is not None:
                goal = np.asarray(cfg.goal, dtype=np.float64)
            else:
                goal = self._draw_goal(rng, desired, centers, radii)
        if "start" in opts:
            start = np.array(opts["start"], dtype=np.float64)
            if start.shape != (self.spec.num_robots, 2) or not np.all(np.isfinite(start)):
                raise ValueError(f"options['start']: must be finite positions of shape ({self.spec.num_robots}, 2)")
            close = close_pairs(start, 2 * r_a)
            if len(close):
                i, j = close[0]
                raise ValueError(f"options['start']: robots {i} and {j} overlap; positions must be collision free")
            self._check_start(start)
        elif self.use_spec_start:
            start = np.array(self.spec.start, dtype=np.float64)
        elif cfg.task == "goal":
            start = self._goal_task_start(rng, space, goal, desired)
        else:
            drawn = self._free_positions(rng, self._box(r_a), space)
            if drawn is None:
                raise ValueError(
                    f"arena={self.arena}: could not place {self.spec.num_robots} robots clear of the obstacles' zones "
                    f"and {cfg.zone_radius:.6g} apart; enlarge the arena or use fewer obstacles"
                )
            start = drawn
        return Episode(desired, *table, shape.degrees.astype(np.int64), centers, radii, goal, start)

    def _draw_goal(
        self, rng: np.random.Generator, desired: FloatArray, centers: FloatArray, radii: FloatArray
    ) -> FloatArray:
        r_a = self.spec.robot_radius
        reach = float(np.max(np.abs(desired))) + r_a + WALL_MARGIN * self.config.length_scale
        x0, y0, wx, wy = self._box(reach)
        n = desired.shape[0]
        space = FreeSpace(centers, radii + r_a, self._d, (x0, y0, wx, wy))
        for _ in range(POINT_ROUNDS):
            u = rng.random(2 * POINTS)
            gx = x0 + wx * u[0::2]
            gy = y0 + wy * u[1::2]
            free = space.free((gx[:, None] + desired[:, 0]).ravel(), (gy[:, None] + desired[:, 1]).ravel())
            ok = free.reshape(POINTS, n).all(axis=1)
            if ok.any():
                k = int(np.argmax(ok))
                return np.array([gx[k], gy[k]])
        raise ValueError(f"obstacles: no goal q* with every slot clear of the obstacles' zones in arena={self.arena}")

    def _goal_task_start(
        self, rng: np.random.Generator, space: FreeSpace, goal: FloatArray, desired: FloatArray
    ) -> FloatArray:
        """Robots in a box of half-side ``max |c_i| + L / 2`` around a start centroid far enough from ``q*``."""
        cfg = self.config
        r_a = self.spec.robot_radius
        half = float(np.max(np.abs(desired))) + 0.5 * cfg.length_scale
        far = (
            cfg.random_field.min_start_goal
            if cfg.random_field is not None
            else 0.5 * min(self.arena[1][0] - self.arena[0][0], self.arena[1][1] - self.arena[0][1])
        )
        x0, y0, wx, wy = self._box(half + r_a)
        for _ in range(START_CENTROIDS):
            for _ in range(POINT_ROUNDS):
                u = rng.random(2)
                s = np.array([x0 + wx * u[0], y0 + wy * u[1]])
                if math.hypot(*(s - goal)) >= far:
                    break
            box = (s[0] - half, s[1] - half, 2 * half, 2 * half)
            start = self._free_positions(rng, box, space)
            if start is not None:
                return start
        raise ValueError(
            f"obstacles: could not place the {self.spec.num_robots} robots clear of the obstacles' zones near a start "
            f"{far:.6g} from the goal in arena={self.arena}"
        )

    def _free_positions(
        self, rng: np.random.Generator, box: tuple[float, float, float, float], space: FreeSpace
    ) -> FloatArray | None:
        """Uniform positions in ``box`` outside every zone of ``space`` and pairwise farther than the robots'
        zone radius (each round redraws the robots that violate either), or None after :data:`START_ROUNDS`."""
        n = self.spec.num_robots
        x0, y0, wx, wy = box
        lo = np.array([x0, y0])
        width = np.array([wx, wy])
        q = lo + width * rng.random((n, 2))
        zone = self.config.zone_radius
        brute = self._brute
        for _ in range(START_ROUNDS):
            bad = ~space.free(q[:, 0], q[:, 1])
            close = candidate_pairs(q, zone, brute)
            bad[close[:, 1]] = True
            redo = np.flatnonzero(bad)
            if redo.size == 0:
                return q
            q[redo] = lo + width * rng.random((redo.size, 2))
        return None


class _Zones:
    """The obstacles of a fixed scene with the robots' zones (inflated radii, the formation's ``d``), in the
    form :func:`~rantzer_envs.envs.nav.scene_checks.check_zone_depth` reads."""

    def __init__(self, centers: FloatArray, inflated: FloatArray, d: float, name: str) -> None:
        self.centers = centers
        self.obstacles = tuple(range(len(inflated)))
        self._zones = np.sqrt(d + inflated * inflated)
        self.name = name

    def zone_radii(self) -> FloatArray:
        return self._zones


def _point(value: object, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={value!r}: must be a finite point [x, y]")
    return arr
