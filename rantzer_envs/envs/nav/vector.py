"""The native batched RantzerNav: ``B`` robots stepped together in numpy (``gymnasium.vector.VectorEnv``).

Same semantics as ``SyncVectorEnv`` over ``B`` single ``RantzerNav`` envs of the same version with the same
seeds: env ``i`` is seeded with ``seed + i``, draws its random scenes from its own generator with the same
sampler, and is auto-reset on the step after it ends (``AutoresetMode.NEXT_STEP``). The step is the single
env's pipeline (:mod:`rantzer_envs.envs.nav.pipeline`) on arrays; only the collision backend differs: the
exact circle sweep of :mod:`rantzer_envs.envs.nav.kernels` instead of pymunk (tested to agree).

Obstacle storage (version 1): random scenes and small fixed scenes keep per-row slot-major tables (every
obstacle of the row's scene); a fixed scene with more than
:data:`~rantzer_envs.envs.nav.single.SCAN_LIMIT` obstacles, shared by every row, goes into one
:class:`~rantzer_envs.envs.nav.spatial.ObstacleIndex`, and each step gathers each row's candidates (the
discs within ``max(s, v_max dt)`` of it), so the cost does not grow with ``M``. The candidates gathered
at the end of a step serve the next step's sweep.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from rantzer_envs.envs.nav import pipeline
from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.envs.nav.gains import GainReporter
from rantzer_envs.envs.nav.geodesic import GeodesicGrid
from rantzer_envs.envs.nav.kernels import (
    Discs,
    Obstacles,
    Relative,
    Sensed,
    geometry,
    overlaps,
    relative,
    sense,
    sweep_fraction,
    sweep_geometry,
    update_geometry,
)
from rantzer_envs.envs.nav.lidar import lidar, ray_angles
from rantzer_envs.envs.nav.pipeline import REWARD_TERMS
from rantzer_envs.envs.nav.sampler import Layout, layout_scene, sample_layout
from rantzer_envs.envs.nav.scene_checks import (
    check_random_scenes,
    check_scene,
    check_start,
    make_layout,
    resolve_sensing,
    validate_scene_kwargs,
)
from rantzer_envs.envs.nav.sensing import sense_geometry, wall_rows
from rantzer_envs.envs.nav.single import SCAN_LIMIT, SceneSpec
from rantzer_envs.envs.nav.spatial import SENTINEL, ObstacleIndex, SlotCandidates
from rantzer_envs.envs.nav.starts import StartSampler
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.validation import as_int, is_int

#: Relative slack added to the reach of the shared-scene index (it only has to be conservative).
_REACH_SLACK = 1e-9
#: Absolute slack of the version 1 sweep's candidate filter, relative to the largest coordinate or radius
#: (above the rounding of the surface distances it reads).
_SWEEP_FLOOR = 1e-9


class RantzerNavVectorEnv(VectorEnv):
    """``num_envs`` RantzerNav robots in one numpy state; the arguments are those of the single env.

    Parameters
    ----------
    num_envs : int
        ``B``.
    scene : preset name, path, NavScene or None
        One scene for every row, or None for a new random scene per row and episode.
    max_episode_steps : int or None
        Truncation after that many steps (``gymnasium.make_vec`` passes the spec's 1000).
    render_mode : None
        The batched env does not render (use a single env).
    **kwargs
        :class:`~rantzer_envs.envs.nav.config.NavConfig` fields (version 0: table observations only).

    Notes
    -----
    ``reset(options={"scene": ...})`` switches every row; ``reset(options={"reset_mask": mask})`` resets only
    the rows where ``mask`` is True (as Gymnasium's ``SyncVectorEnv``), returning the whole batch.
    :meth:`scene_at` returns row ``i``'s current scene. With ``report_gains``, the infos of a reset and of
    every step that auto-resets rows carry ``info["gains"][name]`` ``(B,)`` with the mask
    ``info["gains"]["_" + name]`` of the rows that started a new episode (as ``SyncVectorEnv`` batches the
    single env's reset info), so a policy takes each row's gains from the infos
    (``AnalyticNavPolicy.update_gains``) and never asks which scene a row holds.
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int,
        scene: SceneSpec = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        as_int(num_envs, "num_envs", minimum=1)
        if max_episode_steps is not None and (not is_int(max_episode_steps) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps={max_episode_steps!r}: must be None or an integer >= 1")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the batched env does not render; use a single env")
        self.config = cfg = NavConfig.from_kwargs(**kwargs)
        if cfg.observation_mode != "table" and cfg.version == 0:
            raise ValueError(
                f"observation_mode={cfg.observation_mode!r}: the batched version 0 env supports 'table' only; "
                "use version 1 (RantzerNav-v1) or SyncVectorEnv for lidar"
            )
        self.version = cfg.version
        # version 1 random scenes: no point in more active zones than the table holds
        self._max_active = cfg.max_obstacles if cfg.version >= 1 and cfg.observation_mode == "table" else None
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        fixed = None if scene is None else nav_scene(scene)
        validate_scene_kwargs(cfg, fixed)
        self.sensing_range, self.position_bound = resolve_sensing(cfg, fixed)
        self.lidar_range = cfg.lidar_range if cfg.lidar_range is not None else self.sensing_range
        self.layout = make_layout(cfg)
        self.single_observation_space = self.layout.observation_space(
            self.position_bound, self.sensing_range, self.lidar_range, local=cfg.version >= 1
        )
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._fixed_scene = fixed
        self._checked: tuple[NavScene, Any] | None = None
        self._start_sampler: StartSampler | None = None
        if fixed is not None:
            self._scene_arena(fixed)
        self._step_len = cfg.v_max * cfg.dt
        n = num_envs
        self._q = np.zeros((n, 2))
        self._goal = np.zeros((n, 2))
        self._angles = ray_angles(cfg.num_rays)
        self._count = np.zeros(n, dtype=np.int64)
        self._gains = GainReporter(cfg.report_gains)
        self._index: ObstacleIndex | None = None  # version 1, a large fixed scene: shared by every row
        self._lidar_index: ObstacleIndex | None = None
        self._slots_of: SlotCandidates | None = None  # the candidates of every row in the shared index
        self._d = np.zeros(n)
        self._use_scene(fixed)
        self._dist = np.zeros(n)
        self._pdist = np.zeros(n)  # the progress term's distance (straight-line or geodesic)
        self._geo_grid: GeodesicGrid | None = None
        self._geo_fields: NDArray[np.float64] | None = None
        self._geo_fixed: tuple[NavScene, NDArray[np.float64]] | None = None
        self._steps = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._layouts: list[Layout | None] = [None] * n
        self._scenes: list[NavScene | None] = [None] * n
        self._rel = relative(self._q, self._ob)
        self._started = False

    # -- obstacle storage ------------------------------------------------------------------------------------
    def _slots(self, scene: NavScene | None) -> int:
        """Obstacle slots per row: ``K`` (version 0), the scene's ``M`` (version 1; 0 for a shared index)."""
        if self.version == 0:
            return self.config.max_obstacles
        m = self.config.random_scenes.num_obstacles if scene is None else len(scene.obstacles)
        return 0 if scene is not None and m > SCAN_LIMIT else m

    def _alloc(self, k: int) -> None:
        """Slot-major obstacle table (see kernels.py): row k of every array is obstacle slot k."""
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
        self._raw = np.zeros((k, n))  # version 1 lidar: the obstacles' own radii
        # version 1: the candidate discs (the per-row slots, or gathered from the index) and their geometry
        self._discs = Discs(self._ob.cx, self._ob.cy, self._ob.radius, self._ob.r2)
        self._geo = geometry(self._q, self._discs)

    def _use_scene(self, scene: NavScene | None) -> None:
        """Storage for the scene every row will hold: per-row slots, or (a large fixed scene) a shared index."""
        self._alloc(self._slots(scene))
        self._index = self._lidar_index = None
        self._slots_of = None
        self._pad = SENTINEL if self.version >= 1 else 0.0  # the centre of unused slots
        if scene is None:
            spec = self.config.random_scenes
            extent = max(map(abs, (*spec.arena[0], *spec.arena[1]))) + spec.radius_range[1] + spec.robot_radius
        else:
            extent = float(np.max(np.abs(scene.centers), initial=0.0) + np.max(scene.inflated_radii, initial=0.0))
        self._sweep_floor = _SWEEP_FLOOR * (1.0 + extent)
        if self.version >= 1 and scene is not None and len(scene.obstacles) > SCAN_LIMIT:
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
        ob.lo[i] = arena[0]
        ob.hi[i] = arena[1]
        ob.rho[i] = rho

    def _scene_arena(self, scene: NavScene) -> Any:
        """:func:`check_scene` once per scene (rows reload a fixed scene at every reset to draw a start)."""
        if self._checked is None or self._checked[0] is not scene:
            self._checked = (scene, check_scene(scene, self.config, self.sensing_range, self.position_bound))
        return self._checked[1]

    def _starts(self, scene: NavScene) -> StartSampler:
        """The start sampler of ``scene`` (drawn clear of every zone and wall, the draws of ``sample_start``)."""
        if self._start_sampler is None or self._start_sampler.scene is not scene:
            self._start_sampler = StartSampler(scene, self._scene_arena(scene))
        return self._start_sampler

    def _load_scene_row(self, i: int, scene: NavScene) -> None:
        arena = self._scene_arena(scene)
        self._fill_row(i, scene.centers, scene.inflated_radii, arena, scene.robot_radius)
        if self._index is None and (m := len(scene.obstacles)):
            self._raw[:m, i] = scene.radii
        self._d[i] = scene.repulsion.d
        self._goal[i] = scene.goal
        self._scenes[i] = scene
        self._layouts[i] = None
        if scene.start is not None:
            self._q[i] = check_start(scene.start, scene, arena, "scene.start")
        else:
            start = self._starts(scene).draw([self._rng(i)])[0]
            self._q[i] = check_start((float(start[0]), float(start[1])), scene, arena)

    def _load_layouts(self, rows: list[int], layouts: list[Layout]) -> None:
        """Random scenes into ``rows`` with one array assignment per field (resets are per step hot path)."""
        spec = self.config.random_scenes
        ob = self._ob
        m = spec.num_obstacles
        if m:
            centers = np.array([lay.centers for lay in layouts]).reshape(len(rows), m, 2).T  # (2, m, rows)
            raw = np.array([lay.radii for lay in layouts]).reshape(len(rows), m).T
            inflated = raw + spec.robot_radius
            ob.cx[:m, rows] = centers[0]
            ob.cy[:m, rows] = centers[1]
            ob.radius[:m, rows] = inflated
            ob.r2[:m, rows] = inflated * inflated
            ob.mask[:m, rows] = True
            self._raw[:m, rows] = raw
        if m < ob.cx.shape[0]:
            self._clear_slots(m, rows)
        (x0, y0), (x1, y1) = spec.arena
        ob.lo[rows] = (x0, y0)
        ob.hi[rows] = (x1, y1)
        ob.rho[rows] = spec.robot_radius
        self._d[rows] = spec.repulsion.d
        ends = np.array([(lay.goal, lay.start) for lay in layouts])  # (rows, 2, 2)
        self._goal[rows] = ends[:, 0]
        self._q[rows] = ends[:, 1]
        for i, lay in zip(rows, layouts):
            self._layouts[i] = lay
            self._scenes[i] = None

    def _reset_rows(self, rows: NDArray[np.intp]) -> None:
        fixed = self._fixed_scene
        if fixed is None:
            spec = self.config.random_scenes
            idx = rows.tolist()
            self._load_layouts(idx, [sample_layout(self._rng(i), spec, self._max_active) for i in idx])
        else:
            holding = []
            for i in rows.tolist():
                if self._scenes[i] is not fixed:
                    self._load_scene_row(i, fixed)
                else:
                    holding.append(i)
            if holding and fixed.start is None:  # the rows hold the scene already: only new starts
                self._q[holding] = self._starts(fixed).draw([self._rng(i) for i in holding])
            elif holding:
                self._q[holding] = fixed.start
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
            grid = self._geo_grid = GeodesicGrid(arena, self.config.geodesic_resolution)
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
            layout = self._layouts[i]
            assert layout is not None
            scene = layout_scene(layout, self.config.random_scenes)
            self._scenes[i] = scene
        return scene

    @property
    def positions(self) -> NDArray[np.float64]:
        """Robot positions, shape ``(B, 2)`` (a copy)."""
        return self._q.copy()

    # -- infos -----------------------------------------------------------------------------------------------
    def _infos(
        self,
        terms: dict[str, NDArray[np.float64]],
        success: NDArray[np.bool_],
        collision: NDArray[np.bool_],
        dist: NDArray[np.float64],
        clear: NDArray[np.float64],
    ) -> dict[str, Any]:
        n = self.num_envs
        local = self.version >= 1
        # every "_name" mask is all True: rows of one array (distinct objects, one allocation)
        ones = iter(np.ones((len(REWARD_TERMS) + 5 + local, n), dtype=bool))
        rt: dict[str, Any] = {}
        for name in REWARD_TERMS:
            rt[name] = terms[name]
            rt[f"_{name}"] = next(ones)
        return {
            "reward_terms": rt,
            "_reward_terms": next(ones),
            "is_success": success,
            "_is_success": next(ones),
            "collision": collision,
            "_collision": next(ones),
            "distance": dist,
            "_distance": next(ones),
            "clearance": clear,
            "_clearance": next(ones),
            **({"num_sensed": self._count.copy(), "_num_sensed": next(ones)} if local else {}),
        }

    def _add_gains(self, infos: dict[str, Any], rows: NDArray[np.intp]) -> dict[str, Any]:
        """``infos["gains"]`` for the rows that started an episode (nothing when none did or none is asked)."""
        if not self._gains or rows.size == 0:
            return infos
        n = self.num_envs
        mask = np.zeros(n, dtype=bool)
        mask[rows] = True
        gains: dict[str, Any] = {}
        for name in self._gains.names:
            gains[name] = np.zeros(n)
            gains[f"_{name}"] = mask.copy()
        fixed = self._fixed_scene is not None
        for i in rows.tolist():
            for name, value in self._gains.gains(self.scene_at(i), fixed).items():
                gains[name][i] = value
        infos["gains"] = gains
        infos["_gains"] = mask
        return infos

    def _sense(self, q: NDArray[np.float64], rel: Relative) -> Sensed:
        """What every robot senses at positions ``q`` ``(B, 2)`` (``rel``: the relative geometry there)."""
        return sense(q, self._goal, self._ob, self.sensing_range, self.layout, rel)

    # -- gymnasium API ---------------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        elif isinstance(seed, (list, tuple)) and len(seed) == n:
            seeds = list(seed)
        else:
            raise ValueError(f"seed={seed!r}: must be None, an int or a list of {n} seeds")
        for i, row_seed in enumerate(seeds):
            if row_seed is not None:
                self._rngs[i], _ = seeding.np_random(row_seed)
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"options={options!r}: must be a dict or None")
        unknown = sorted(set(map(str, options)) - {"scene", "reset_mask"})
        if unknown:
            raise ValueError(
                f"options: unknown key(s) {unknown}; the batched env accepts only 'scene' and 'reset_mask'"
            )
        rows = np.arange(n)
        if "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(f"options['reset_mask']: must be a bool array of shape ({n},), got {mask!r}")
            if "scene" in options:
                raise ValueError("options: 'scene' switches every row and cannot be combined with 'reset_mask'")
            if not self._started and not mask.all():
                raise ValueError("options['reset_mask']: the first reset must reset every row")
            rows = np.flatnonzero(mask)
        if "scene" in options:
            new = None if options["scene"] is None else nav_scene(options["scene"])
            if new is None:
                check_random_scenes(self.config, self.sensing_range, self.position_bound)
            else:
                self._scene_arena(new)
            self._fixed_scene = new
            self._scenes = [None] * n
            self._use_scene(new)
        self._reset_rows(rows)
        self._started = True
        self._autoreset[rows] = False
        if self.version >= 1:
            if self._slots_of is not None:
                self._slots_of.update(self._q)
            self._geo = geometry(self._q, self._discs)
            s = self._sense_local(self._q)
        else:
            self._rel = relative(self._q, self._ob)
            s = self._sense(self._q, self._rel)
        self._dist = s.distance
        self._pdist = self._progress_distance(self._q, s.distance)
        zeros = {name: np.zeros(n) for name in REWARD_TERMS}
        no = np.zeros(n, dtype=bool)
        return s.obs, self._add_gains(self._infos(zeros, no, no.copy(), s.distance.copy(), s.clearance), rows)

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if not self._started:
            raise RuntimeError("RantzerNavVectorEnv: call reset() before step()")
        a = np.array(actions, dtype=np.float64)  # a copy: saturated in place below
        n = self.num_envs
        if a.shape != (n, 2):
            raise ValueError(f"actions: must have shape ({n}, 2), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            raise ValueError(f"actions: rows {bad[:10].tolist()} are not finite (NaN or inf)")
        ax, ay = pipeline.saturate(a[:, 0], a[:, 1], np)
        dx, dy = pipeline.displacement(ax, ay, self._step_len)
        delta = np.stack((dx, dy), axis=1)
        q = self._q
        if self.version >= 1:
            new, collided, resetting, s = self._move_local(q, delta)
        else:
            new, collided, resetting, s = self._move_v0(q, delta)
        keep = ~resetting
        collided &= keep
        success, terminated = pipeline.outcome(s.distance, self.config.goal_tolerance, collided)
        success &= keep
        terminated &= keep
        pdist = self._progress_distance(new, s.distance)
        terms = pipeline.reward_terms(self.config.reward_weights, self._pdist, pdist, success, collided)
        terms["progress"] = np.where(keep, terms["progress"], 0.0)
        terms["time"] = np.where(keep, terms["time"], 0.0)
        reward = pipeline.total_reward(terms)
        if self.max_episode_steps is not None:
            truncated = (self._steps >= self.max_episode_steps) & keep
        else:
            truncated = np.zeros(n, dtype=bool)
        self._dist = s.distance
        self._pdist = pdist
        self._autoreset = terminated | truncated
        infos = self._infos(terms, success, collided, s.distance.copy(), s.clearance)
        return s.obs, reward, terminated, truncated, self._add_gains(infos, np.flatnonzero(resetting))

    def _collide(self, q: NDArray[np.float64], delta: NDArray[np.float64], ob: Obstacles, rel: Relative | None) -> Any:
        """The collision backend: exact circle sweep; the new positions and the collided rows."""
        return self._back_off(q, delta, sweep_fraction(q, delta, ob, rel))

    def _move_v0(self, q: NDArray[np.float64], delta: NDArray[np.float64]) -> Any:
        """Version 0: collide, stay put where the disc would overlap, auto-reset, sense every slot."""
        ob = self._ob
        rel0 = self._rel
        new, collided = self._collide(q, delta, ob, rel0)
        rel = relative(new, ob)
        inside = overlaps(new, ob, rel)
        if inside.any():  # never end inside: those rows stay put (as the single env does)
            new[inside] = q[inside]
            collided = collided | inside
            for now, before in zip(rel, rel0):
                now[:, inside] = before[:, inside]
        resetting = self._autoreset
        self._q = new
        self._steps += 1
        if resetting.any():  # NEXT_STEP autoreset: these rows start a new episode instead
            rows = np.flatnonzero(resetting)
            self._reset_rows(rows)
            ox = ob.cx[:, rows] - new[rows, 0]
            oy = ob.cy[:, rows] - new[rows, 1]
            rel.ox[:, rows] = ox
            rel.oy[:, rows] = oy
            rel.d2[:, rows] = ox * ox + oy * oy
        self._rel = rel
        return new, collided, resetting, self._sense(new, rel)

    def _move_local(self, q: NDArray[np.float64], delta: NDArray[np.float64]) -> Any:
        """Version 1: collide against the candidates at ``q``, auto-reset, then find the geometry at the final
        positions once (rows whose disc would end inside stay put), which the sensing and the next step's
        sweep share."""
        ob = self._ob
        rho = ob.rho[:, None]
        alpha = sweep_geometry(q, delta, self._geo, self._discs, ob.lo + rho, ob.hi - rho, self._sweep_floor)
        new, collided = self._back_off(q, delta, alpha)
        resetting = self._autoreset
        self._q = new
        self._steps += 1
        if resetting.any():  # NEXT_STEP autoreset: these rows start a new episode instead (at a free start)
            self._reset_rows(np.flatnonzero(resetting))
        discs = self._discs
        if self._slots_of is not None:
            self._slots_of.update(new)  # in place: the sweep above was the last reader of the old candidates
        geo = geometry(new, discs)
        wall = self._wall_clearance(new)
        inside = np.minimum(wall, np.minimum.reduce(geo.surface, axis=0, initial=np.inf)) <= 0.0
        inside &= ~resetting
        if inside.any():  # never end inside: those rows stay put (as the single env does)
            rows = np.flatnonzero(inside)
            new[rows] = q[rows]
            collided |= inside
            wall[rows] = self._wall_clearance(new[rows], rows)
            if self._slots_of is not None:
                self._slots_of.update(new[rows], rows)
            update_geometry(geo, new, discs, rows)
        self._discs, self._geo = discs, geo
        return new, collided, resetting, self._sense_local(new, wall)

    def _wall_clearance(self, q: NDArray[np.float64], rows: Any = slice(None)) -> NDArray[np.float64]:
        ob = self._ob
        lo, hi = ob.lo[rows], ob.hi[rows]
        return pipeline.wall_clearance(q[:, 0], q[:, 1], lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1], ob.rho[rows], np)

    def _back_off(
        self, q: NDArray[np.float64], delta: NDArray[np.float64], alpha: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """The positions after the motions stopped at ``alpha`` (backed off from the contact), and the
        collided rows."""
        collided = alpha < 1.0
        if not collided.any():
            return q + delta, collided
        frac = np.ones(q.shape[0])
        frac[collided] = pipeline.back_off(alpha[collided], delta[collided, 0], delta[collided, 1], np)
        return q + frac[:, None] * delta, collided

    def _sense_local(self, q: NDArray[np.float64], wall: NDArray[np.float64] | None = None) -> Sensed:
        """Version 1 sensing at ``q`` from the geometry there (``wall``: the wall clearance at ``q``): the K
        nearest in range, the walls in range (or the lidar)."""
        ob = self._ob
        n = q.shape[0]
        geo = self._geo
        table = self.layout.mode == "table"
        k = self.config.max_obstacles if table else 1
        d = float(self._d[0]) if bool(np.all(self._d == self._d[0])) else self._d
        goal = self._goal - q
        rows = None
        if table:  # sensed straight into the float32 observations (each value rounded once, as the single env)
            buf = np.zeros((n, self.layout.size), dtype=np.float32)
            goal_view, rows, walls = self.layout.table_views(buf)
            goal_view[:] = goal
        t = sense_geometry(
            q, geo.ox, geo.oy, geo.d2, geo.surface, self._discs.radius, k, self.sensing_range, d, table, rows
        )
        self._count = t.count
        if wall is None:
            wall = self._wall_clearance(q)
        clear = np.minimum(np.minimum(wall, t.clearance), self.sensing_range)
        if table:
            wall_rows(q, ob.lo, ob.hi, self.sensing_range, ob.rho, walls)
            obs = buf
        else:
            obs = self.layout.encode(goal, lidar=self._lidar(q))
        return Sensed(obs, np.sqrt(goal[:, 0] * goal[:, 0] + goal[:, 1] * goal[:, 1]), clear)

    def _lidar(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        ob = self._ob
        has = np.ones(q.shape[0], dtype=bool)
        if self._lidar_index is None:
            cx, cy, raw, mask = ob.cx.T, ob.cy.T, self._raw.T, ob.mask.T
        else:
            g = self._lidar_index.gather(q)
            cx, cy, raw, mask = g.cx, g.cy, g.radius, g.mask
        return lidar(q, cx, cy, raw, mask, ob.lo, ob.hi, has, self._angles, self.lidar_range)

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (no worker processes, no window)."""
