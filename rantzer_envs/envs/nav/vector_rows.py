"""Rows of the batched RantzerNav: obstacle storage, scenes and starts loaded into rows, and resets.

:class:`NavRows` is the state of :class:`~rantzer_envs.envs.nav.vector.RantzerNavVectorEnv`'s rows (the env
owns one). Random scenes and small fixed scenes keep per-row slot-major tables (every obstacle of the row's
scene); a fixed scene with more than :data:`~rantzer_envs.envs.nav.single.SCAN_LIMIT` obstacles, shared by
every row, goes into one :class:`~rantzer_envs.scenes.spatial.ObstacleIndex`, whose per-row candidates
(:class:`~rantzer_envs.world.candidates.SlotCandidates`) the step reads. Each row draws from its own
generator, by the one episode sampler (:mod:`~rantzer_envs.scenes.sampling`): row ``i`` plays the episodes
drawn from its own generator, which a single env given them plays alike. Each row holds its next random
episode (or random start in a fixed scene) drawn ahead; when a resetting row has none, every row without one
draws its next in one call (the sampler's fixed cost is paid once for many rows, not at every step). A row's
``k``-th episode is still the ``k``-th draw of its own generator: it does not depend on when, or with how many
others, the row resets.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray

from rantzer_envs.envs.nav.compiled import compiled_free_search, compiled_kernels, compiled_placer, compiled_search
from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.envs.nav.geodesic import GeodesicGrid
from rantzer_envs.envs.nav.scene_checks import check_scene, check_start
from rantzer_envs.envs.nav.single import SCAN_LIMIT
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.sampling import (
    FreeSpace,
    SceneDraws,
    draw_free_points,
    draw_scenes,
    scene_draws,
    scene_free_space,
)
from rantzer_envs.scenes.spatial import SENTINEL, ObstacleIndex
from rantzer_envs.world.candidates import SlotCandidates
from rantzer_envs.world.contact import Discs, geometry

#: Relative slack added to the reach of the shared-scene index (it only has to be conservative).
_REACH_SLACK = 1e-9
#: Absolute slack of the sweep's candidate filter, relative to the largest coordinate or radius
#: (above the rounding of the surface distances it reads).
_SWEEP_FLOOR = 1e-9


class Obstacles(NamedTuple):
    """Slot-major obstacle table of ``B`` envs.

    Centres ``cx, cy``, inflated radii ``radius`` and their squares ``r2``, used ``mask``, all ``(M, B)``;
    arena corners ``lo, hi`` ``(B, 2)``; robot radius ``rho`` ``(B,)``.
    """

    cx: NDArray[np.float64]
    cy: NDArray[np.float64]
    radius: NDArray[np.float64]
    r2: NDArray[np.float64]
    mask: NDArray[np.bool_]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    rho: NDArray[np.float64]


class NavRows:
    """The rows' state of the batched env: positions, goals, obstacle storage, scenes, step counts, and the
    row resets (see the module docstring). The env (:class:`~rantzer_envs.envs.nav.vector.RantzerNavVectorEnv`)
    owns one, and its stepper reads and writes it.

    Parameters
    ----------
    config : NavConfig
    num_envs : int
    fixed : NavScene or None
        The scene of every row (None: random scenes).
    sensing_range, position_bound, lidar_range : float
        The env's, resolved from ``config`` and ``fixed``.
    fast : module or None
        :mod:`~rantzer_envs.envs.nav.fast_kernels` when the env steps on the compiled kernels (the rows' random
        scenes are then loaded in compiled code too).
    """

    def __init__(
        self,
        config: NavConfig,
        num_envs: int,
        fixed: NavScene | None,
        sensing_range: float,
        position_bound: float,
        lidar_range: float,
        fast: ModuleType | None,
    ) -> None:
        self.config = config
        self.num_envs = n = num_envs
        self.sensing_range = sensing_range
        self.position_bound = position_bound
        self.lidar_range = lidar_range
        self._fast = fast
        # random scenes: no point in more active zones than the table holds
        self._max_active = config.max_obstacles if config.observation_mode == "table" else None
        self._fixed_scene = fixed
        self._checked: tuple[NavScene, Any] | None = None
        self._start_space: tuple[NavScene, FreeSpace] | None = None  # where a fixed scene's random starts lie
        if fixed is not None:
            self._scene_arena(fixed)
        self._step_len = config.v_max * config.dt
        self._q = np.zeros((n, 2))
        #: a unicycle's (or diff drive's) kinematics, None for the holonomic robot; the rows' headings and last
        #: commands ``(v, omega)`` (for the acceleration limits)
        self._kin = config.robot_kinematics
        self._theta = np.zeros(n)
        self._command = np.zeros((n, 2))
        #: the headings' cosines and sines, each with the heading it holds them for (NaN: none), padded as the
        #: compiled kernels' scratch rows: a heading's are computed at its episode's start, then carried by the
        #: steps' angle-addition formulas (:func:`~rantzer_envs.envs.nav.heading.heading_trig`)
        self._trig = np.full((3, n + 8), np.nan)
        self._goal = np.zeros((n, 2))
        self._count = np.zeros(n, dtype=np.int64)  # the obstacles sensed in range at the last sensing
        self._index: ObstacleIndex | None = None  # a large fixed scene: shared by every row
        self._lidar_index: ObstacleIndex | None = None
        self._slots_of: SlotCandidates | None = None  # the candidates of every row in the shared index
        self._d = np.zeros(n)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._place = compiled_placer()  # the sampler's compiled twin (None: numpy), the same scenes
        self._search = compiled_search()
        self._start0 = np.zeros((n, 2))  # the start of each row's random scene
        self._use_scene(fixed)
        self._dist = np.zeros(n)
        self._pdist = np.zeros(n)  # the progress term's distance (straight-line or geodesic)
        self._geo_grid: GeodesicGrid | None = None
        self._geo_fields: NDArray[np.float64] | None = None
        self._geo_fixed: tuple[NavScene, NDArray[np.float64]] | None = None
        self._steps = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._scenes: list[NavScene | None] = [None] * n
        self._started = False

    # -- obstacle storage ------------------------------------------------------------------------------------
    def _slots(self, scene: NavScene | None) -> int:
        """Obstacle slots per row: the scene's ``M`` (0 for a shared index)."""
        m = self.config.random_scenes.num_obstacles if scene is None else len(scene.obstacles)
        return 0 if scene is not None and m > SCAN_LIMIT else m

    def _alloc(self, k: int) -> None:
        """Slot-major obstacle table (:class:`Obstacles`): row k of every array is obstacle slot k."""
        n = self.num_envs
        self._ob = Obstacles(
            cx=np.zeros((k, n)),
            cy=np.zeros((k, n)),
            radius=np.zeros((k, n)),
            r2=np.zeros((k, n)),
            mask=np.zeros((k, n), dtype=bool),
            lo=np.zeros((n, 2)),
            hi=np.ones((n, 2)),
            rho=np.zeros(n),
        )
        self._inner_lo = np.zeros((n, 2))
        self._inner_hi = np.ones((n, 2))
        self._raw = np.zeros((k, n))  # the lidar's obstacles: their own radii
        # the candidate discs (the per-row slots, or gathered from the index) and their geometry
        self._discs = Discs(self._ob.cx, self._ob.cy, self._ob.radius, self._ob.r2)
        self._geo = geometry(self._q, self._discs)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_fast"] = self._fast is not None  # compiled code: found again on unpickling
        state["_place"] = state["_search"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        # where numba cannot be imported the rows continue on numpy (the same results)
        self._fast = compiled_kernels() if state["_fast"] else None
        self._place = compiled_placer()
        self._search = compiled_search()
        if self._slots_of is not None:  # the candidate discs are views of the shared index's per-row table
            c = self._slots_of
            self._discs = Discs(c.cx, c.cy, c.radius, c.r2)

    def _set_arena(self, rows: Any, lo: Any, hi: Any, rho: float) -> None:
        """The arena ``[lo, hi]`` and robot radius of ``rows``, and the box the robot centre stays in."""
        ob = self._ob
        ob.lo[rows] = lo
        ob.hi[rows] = hi
        ob.rho[rows] = rho
        self._inner_lo[rows] = ob.lo[rows] + rho  # the sweep's walls: the arena shrunk by the robot radius
        self._inner_hi[rows] = ob.hi[rows] - rho

    def _use_scene(self, scene: NavScene | None) -> None:
        """Storage for the scene every row will hold: per-row slots, or (a large fixed scene) a shared index."""
        self._alloc(self._slots(scene))
        self._index = self._lidar_index = None
        self._slots_of = None
        self._start_space = None
        self._stock: tuple[NDArray[np.float64], ...] | None = None  # each row's next draw (where stocked)
        self._stocked = np.zeros(self.num_envs, dtype=bool)
        self._pad = SENTINEL  # the centre of unused slots
        if scene is None:
            spec = self.config.random_scenes
            extent = max(map(abs, (*spec.arena[0], *spec.arena[1]))) + spec.radius_range[1] + spec.robot_radius
            # every random scene has the spec's arena, robot and zones: set once, not at each row's reset
            self._set_arena(slice(None), spec.arena[0], spec.arena[1], spec.robot_radius)
            self._d[:] = spec.repulsion.d
        else:
            extent = float(np.max(np.abs(scene.centers), initial=0.0) + np.max(scene.inflated_radii, initial=0.0))
        self._sweep_floor = _SWEEP_FLOOR * (1.0 + extent)
        if scene is not None and len(scene.obstacles) > SCAN_LIMIT:
            reach = max(self.sensing_range, self._step_len) * (1.0 + _REACH_SLACK)
            self._index = ObstacleIndex(scene.centers, scene.inflated_radii, reach)
            self._slots_of = SlotCandidates(self._index, self.num_envs)
            c = self._slots_of
            self._discs = Discs(c.cx, c.cy, c.radius, c.r2)
            if self.config.observation_mode == "lidar":
                self._lidar_index = ObstacleIndex(scene.centers, scene.radii, self.lidar_range)

    # -- rows ------------------------------------------------------------------------------------------------
    def _rng(self, i: int) -> np.random.Generator:
        rng = self._rngs[i]
        if rng is None:
            rng, _ = seeding.np_random()
            self._rngs[i] = rng
        return rng

    def _clear_slots(self, first: int, rows: Any) -> None:
        """Empty the slots ``first:`` of ``rows``: radius 0, centre at the pad, masked out."""
        ob = self._ob
        for arr in (ob.radius, ob.r2, self._raw):
            arr[first:, rows] = 0.0
        ob.cx[first:, rows] = ob.cy[first:, rows] = self._pad
        ob.mask[first:, rows] = False

    def _fill_row(self, i: int, centers: Any, inflated: Any, arena: Any, rho: float) -> None:
        ob = self._ob
        m = len(inflated)
        self._clear_slots(0, i)
        if m and self._index is None:
            c = np.asarray(centers, dtype=np.float64).reshape(m, 2)
            ob.cx[:m, i] = c[:, 0]
            ob.cy[:m, i] = c[:, 1]
            ob.radius[:m, i] = inflated
            ob.r2[:m, i] = ob.radius[:m, i] * ob.radius[:m, i]
            ob.mask[:m, i] = True
        self._set_arena([i], arena[0], arena[1], rho)

    def _scene_arena(self, scene: NavScene) -> Any:
        """:func:`check_scene` once per scene (rows reload a fixed scene at every reset to draw a start)."""
        if self._checked is None or self._checked[0] is not scene:
            self._checked = (scene, check_scene(scene, self.config, self.sensing_range, self.position_bound))
        return self._checked[1]

    def _free_space(self, scene: NavScene) -> FreeSpace:
        """Where random starts of ``scene`` are drawn (clear of every zone and wall), built once per scene."""
        if self._start_space is None or self._start_space[0] is not scene:
            self._start_space = (scene, scene_free_space(scene, self._scene_arena(scene)))
        return self._start_space[1]

    def _load_scene_row(self, i: int, scene: NavScene) -> None:
        arena = self._scene_arena(scene)
        self._fill_row(i, scene.centers, scene.inflated_radii, arena, scene.robot_radius)
        if self._index is None and (m := len(scene.obstacles)):
            self._raw[:m, i] = scene.radii
        self._d[i] = scene.repulsion.d
        self._goal[i] = scene.goal
        self._scenes[i] = scene
        if scene.start is not None:
            self._q[i] = check_start(scene.start, scene, arena, "scene.start")

    def _load_draws(self, rows: NDArray[np.intp], drawn: SceneDraws) -> None:
        """Random scenes into ``rows`` with one array assignment per field (resets are per step hot path; the
        arena and zones, the same for every random scene, are set by :meth:`_use_scene`)."""
        spec = self.config.random_scenes
        ob = self._ob
        m = spec.num_obstacles
        if m and self._fast is not None:
            self._fast.load_scenes(rows, drawn.cx, drawn.cy, drawn.radius, spec.robot_radius, *ob[:5], self._raw)
        elif m:
            inflated = drawn.radius.T + spec.robot_radius
            ob.cx[:m, rows] = drawn.cx.T
            ob.cy[:m, rows] = drawn.cy.T
            ob.radius[:m, rows] = inflated
            ob.r2[:m, rows] = inflated * inflated
            ob.mask[:m, rows] = True
            self._raw[:m, rows] = drawn.radius.T
        if m < ob.cx.shape[0]:
            self._clear_slots(m, rows)
        self._goal[rows] = drawn.goal
        self._q[rows] = drawn.start
        self._start0[rows] = drawn.start
        for i in rows.tolist():
            self._scenes[i] = None

    def _row_draw(self, i: int) -> SceneDraws:
        """The random scene row ``i`` holds, read back from its tables."""
        m = self.config.random_scenes.num_obstacles
        ob = self._ob
        one = slice(i, i + 1)
        return SceneDraws(ob.cx[:m, one].T, ob.cy[:m, one].T, self._raw[:m, one].T, self._goal[one], self._start0[one])

    def _take(
        self, rows: NDArray[np.intp], draw: Callable[[list[np.random.Generator]], Sequence[NDArray[np.float64]]]
    ) -> tuple[NDArray[np.float64], ...]:
        """The next draw of each of ``rows`` (module docstring), from the rows' stock: when one of them has none,
        every row without one draws its next first, in one call of ``draw`` (generators -> arrays ``(n, ...)``).
        """
        stocked = self._stocked
        if not stocked[rows].all():
            fill = np.flatnonzero(~stocked)
            drawn = draw([self._rng(i) for i in fill.tolist()])
            if self._stock is None:
                self._stock = tuple(np.zeros((self.num_envs, *field.shape[1:])) for field in drawn)
            for have, new in zip(self._stock, drawn):
                have[fill] = new
            stocked[fill] = True
        assert self._stock is not None
        stocked[rows] = False
        return tuple(field[rows] for field in self._stock)

    def _with_headings(
        self, draw: Callable[[list[np.random.Generator]], Sequence[NDArray[np.float64]]]
    ) -> Callable[[list[np.random.Generator]], Sequence[NDArray[np.float64]]]:
        """``draw`` followed, for a robot with a heading, by each generator's heading (uniform in ``[-pi, pi)``,
        drawn after its episode as the single env draws it), as the last field."""
        if self._kin is None:
            return draw

        def with_headings(rngs: list[np.random.Generator]) -> Sequence[NDArray[np.float64]]:
            fields = draw(rngs)
            return (*fields, np.array([rng.uniform(-np.pi, np.pi) for rng in rngs], dtype=np.float64))

        return with_headings

    def _take_draws(self, rows: NDArray[np.intp]) -> SceneDraws:
        """The next random episode of each of ``rows`` (:meth:`_take`); the headings of a unicycle's rows."""
        spec = self.config.random_scenes
        fields = self._take(
            rows,
            self._with_headings(
                lambda rngs: draw_scenes(rngs, spec, self._max_active, self._place, search=self._search)
            ),
        )
        if self._kin is not None:
            self._theta[rows] = fields[-1]
            fields = fields[:-1]
        return SceneDraws._make(fields)

    def _take_starts(self, rows: NDArray[np.intp], scene: NavScene) -> NDArray[np.float64]:
        """The next random start in ``scene`` of each of ``rows`` (:meth:`_take`); the headings of a unicycle's
        rows."""
        space = self._free_space(scene)
        name = f"scene {scene.name!r}"
        fields = self._take(
            rows, self._with_headings(lambda rngs: (draw_free_points(rngs, space, name, compiled_free_search()),))
        )
        if self._kin is not None:
            self._theta[rows] = fields[-1]
        return fields[0]

    def _draw_headings(self, rows: Any) -> None:
        """Each row's heading from its own generator now (an episode whose start is given or fixed)."""
        for i in np.asarray(rows, dtype=np.intp).tolist():
            self._theta[i] = self._rng(i).uniform(-np.pi, np.pi)

    def _reset_rows(self, rows: NDArray[np.intp], given: list[NavScene] | None = None) -> None:
        """Start the next episode of ``rows``: drawn from each row's generator, or (``given``, one scene with a
        start per row of ``rows``, checked by :func:`~rantzer_envs.envs.nav.scene_checks.check_episodes`) the
        episodes given; the rows' stocked draws are kept for their next episodes."""
        fixed = self._fixed_scene
        if fixed is None and given is not None:
            self._load_draws(rows, scene_draws(given))
            for i, scene in zip(rows.tolist(), given):
                self._scenes[i] = scene
            if self._kin is not None:
                self._draw_headings(rows)
        elif fixed is None:
            self._load_draws(rows, self._take_draws(rows))
        elif given is not None:
            for i in rows.tolist():
                if self._scenes[i] is not fixed:
                    self._load_scene_row(i, fixed)
            arena = self._scene_arena(fixed)
            self._q[rows] = [check_start(s.start, fixed, arena, "options['episodes']") for s in given]
            if self._kin is not None:
                self._draw_headings(rows)
        else:
            holding = []
            loaded = []
            for i in rows.tolist():
                if self._scenes[i] is not fixed:
                    self._load_scene_row(i, fixed)
                    loaded.append(i)
                else:
                    holding.append(i)
            if fixed.start is None and rows.size:  # a new random start for every row
                self._q[rows] = self._take_starts(rows, fixed)
                arena = self._scene_arena(fixed)
                for i in loaded:  # a row new to the scene: its start is checked as a given one would be
                    check_start((float(self._q[i, 0]), float(self._q[i, 1])), fixed, arena)
            elif holding:
                self._q[holding] = fixed.start
            if self._kin is not None and fixed.start is not None:
                self._draw_headings(rows)
        if self._kin is not None:
            self._command[rows] = 0.0
        self._steps[rows] = 0
        if self.config.progress_metric == "geodesic":
            self._solve_geodesic(rows)

    def _solve_geodesic(self, rows: NDArray[np.intp]) -> None:
        """Geodesic distance fields of the scenes now in ``rows`` (a fixed scene is solved once).

        Every row has the same arena (switching the scene resets every row), so one grid serves them all.
        """
        ob = self._ob
        i0 = int(rows[0]) if rows.size else 0
        arena = ((float(ob.lo[i0, 0]), float(ob.lo[i0, 1])), (float(ob.hi[i0, 0]), float(ob.hi[i0, 1])))
        grid = self._geo_grid
        if grid is None or grid.arena != arena or self._geo_fields is None:
            grid = self._geo_grid = GeodesicGrid(arena, self.config.geodesic_resolution, self.config.geodesic_clearance)
            self._geo_fields = np.zeros((self.num_envs, grid.size))
            self._geo_fixed = None
        fields = self._geo_fields
        fixed = self._fixed_scene
        for i in rows.tolist():
            if fixed is not None and self._geo_fixed is not None and self._geo_fixed[0] is fixed:
                fields[i] = self._geo_fixed[1]
                continue
            if fixed is not None and self._index is not None:  # a shared large scene: no per-row slots
                fields[i] = grid.field(fixed.centers, fixed.inflated_radii, self._goal[i])
            else:
                m = ob.mask[:, i]
                centers = np.stack((ob.cx[m, i], ob.cy[m, i]), axis=1)
                fields[i] = grid.field(centers, ob.radius[m, i], self._goal[i])
            if fixed is not None:
                self._geo_fixed = (fixed, fields[i].copy())

    def _progress_distance(self, q: NDArray[np.float64], dist: NDArray[np.float64]) -> NDArray[np.float64]:
        """The distances of the progress term at ``q`` ``(B, 2)``; ``dist`` are the straight-line ones."""
        if self.config.progress_metric != "geodesic":
            return dist
        assert self._geo_grid is not None and self._geo_fields is not None
        return self._geo_grid.lookup(self._geo_fields, q, self._goal)

    def scene_at(self, i: int) -> NavScene:
        """The current scene of row ``i`` (built on demand for random scenes)."""
        if not self._started:
            raise RuntimeError("RantzerNavVectorEnv: call reset() first")
        scene = self._scenes[i]
        if scene is None:
            scene = self._row_draw(i).scene(0, self.config.random_scenes)
            self._scenes[i] = scene
        return scene

    @property
    def positions(self) -> NDArray[np.float64]:
        """Robot positions, shape ``(B, 2)`` (a copy)."""
        return self._q.copy()
