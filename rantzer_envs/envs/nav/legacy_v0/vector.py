"""RantzerNav-v0, the batched env (frozen): ``B`` robots in numpy, the observations of the v0 single env.

``RantzerNavVectorEnv(version=0)`` and ``gymnasium.make_vec("RantzerNav-v0", vectorization_mode=
"vector_entry_point")`` build :class:`RantzerNavV0VectorEnv`. Row ``i`` seeded ``seed + i`` draws the episodes of
a v0 single env seeded alike (:mod:`.sampler`, one row at a time), steps with the exact circle sweep of
:mod:`rantzer_envs.world.contact` and senses every slot by centre distance (:mod:`.kernels`); pinned by
``tests/envs/fixtures/nav_v0_rollouts.npz``. Table observations and numpy only. Its documentation is
:class:`~rantzer_envs.envs.nav.vector.RantzerNavVectorEnv`'s.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from rantzer_envs.envs.nav import pipeline
from rantzer_envs.envs.nav.gains import GainReporter
from rantzer_envs.envs.nav.geodesic import GeodesicGrid
from rantzer_envs.envs.nav.layout import make_layout
from rantzer_envs.envs.nav.legacy_v0.kernels import (
    Obstacles,
    Relative,
    Sensed,
    overlaps,
    relative,
    sense,
    sweep_fraction,
)
from rantzer_envs.envs.nav.legacy_v0.sampler import Layout, layout_scene, sample_layout, sample_start
from rantzer_envs.envs.nav.legacy_v0.single import v0_config
from rantzer_envs.envs.nav.pipeline import REWARD_TERMS
from rantzer_envs.envs.nav.scene_checks import (
    batched_reset_request,
    check_episodes,
    check_random_scenes,
    check_scene,
    check_start,
    resolve_sensing,
    validate_scene_kwargs,
)
from rantzer_envs.envs.nav.single import SceneSpec
from rantzer_envs.envs.nav.vector import RESET_KEYS, RantzerNavVectorEnv
from rantzer_envs.envs.nav.vector_fast import resolve_kernels
from rantzer_envs.envs.nav.vector_motion import checked_actions, rows_outcome
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.validation import as_int, is_int
from rantzer_envs.world.contact import offsets


class RantzerNavV0VectorEnv(RantzerNavVectorEnv):
    """The batched ``RantzerNav-v0`` (see the module docstring)."""

    def __init__(
        self,
        num_envs: int,
        scene: SceneSpec = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        kernels: str = "auto",
        **kwargs: Any,
    ) -> None:
        as_int(num_envs, "num_envs", minimum=1)
        if max_episode_steps is not None and (not is_int(max_episode_steps) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps={max_episode_steps!r}: must be None or an integer >= 1")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the batched env does not render; use a single env")
        self.config = cfg = v0_config(kwargs)
        if cfg.observation_mode != "table":
            raise ValueError(
                f"observation_mode={cfg.observation_mode!r}: the batched version 0 env supports 'table' only; "
                "use version 1 (RantzerNav-v1) or SyncVectorEnv for lidar"
            )
        self.version = 0
        resolve_kernels(kernels)
        if kernels == "numba":
            raise ValueError(
                "kernels='numba': the compiled step covers version 1 in table mode only (this env: version 0, "
                f"observation_mode={cfg.observation_mode!r}); pass kernels='auto' or 'numpy'"
            )
        self.kernels = "numpy"
        self._fast = None
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        fixed = None if scene is None else nav_scene(scene)
        validate_scene_kwargs(cfg, fixed)
        self.sensing_range, self.position_bound = resolve_sensing(cfg, fixed)
        self.lidar_range = cfg.lidar_range if cfg.lidar_range is not None else self.sensing_range
        self.layout = make_layout(cfg)
        self.single_observation_space = self.layout.observation_space(
            self.position_bound, self.sensing_range, self.lidar_range, local=False
        )
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._fixed_scene = fixed
        self._checked: tuple[NavScene, Any] | None = None
        if fixed is not None:
            self._scene_arena(fixed)
        self._step_len = cfg.v_max * cfg.dt
        n = num_envs
        self._q = np.zeros((n, 2))
        self._goal = np.zeros((n, 2))
        self._gains = GainReporter(cfg.report_gains)
        self._d = np.zeros(n)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._start0 = np.zeros((n, 2))  # the start of each row's random scene
        self._use_scene(fixed)
        self._dist = np.zeros(n)
        self._pdist = np.zeros(n)
        self._geo_grid: GeodesicGrid | None = None
        self._geo_fields: NDArray[np.float64] | None = None
        self._geo_fixed: tuple[NavScene, NDArray[np.float64]] | None = None
        self._steps = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._scenes: list[NavScene | None] = [None] * n
        self._rel = relative(self._q, self._ob)
        self._started = False

    # -- obstacle storage ------------------------------------------------------------------------------------
    def _use_scene(self, scene: NavScene | None) -> None:
        """Slot-major tables of ``K`` slots per row (see :mod:`.kernels`) for the scene every row will hold."""
        n = self.num_envs
        k = self.config.max_obstacles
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
        self._raw = np.zeros((k, n))  # the obstacles' own radii
        if scene is None:  # every random scene has the spec's arena, robot and zones: set once
            spec = self.config.random_scenes
            self._set_arena(slice(None), spec.arena[0], spec.arena[1], spec.robot_radius)
            self._d[:] = spec.repulsion.d

    def _set_arena(self, rows: Any, lo: Any, hi: Any, rho: float) -> None:
        ob = self._ob
        ob.lo[rows] = lo
        ob.hi[rows] = hi
        ob.rho[rows] = rho

    def _clear_slots(self, first: int, rows: Any) -> None:
        ob = self._ob
        for arr in (ob.cx, ob.cy, ob.radius, ob.r2, self._raw):
            arr[first:, rows] = 0.0
        ob.mask[first:, rows] = False

    def _scene_arena(self, scene: NavScene) -> Any:
        """:func:`check_scene` once per scene (rows reload a fixed scene at every reset to draw a start)."""
        if self._checked is None or self._checked[0] is not scene:
            self._checked = (scene, check_scene(scene, self.config, self.sensing_range, self.position_bound))
        return self._checked[1]

    # -- rows ------------------------------------------------------------------------------------------------
    def _rng(self, i: int) -> np.random.Generator:
        rng = self._rngs[i]
        if rng is None:
            rng, _ = seeding.np_random()
            self._rngs[i] = rng
        return rng

    def _load_scene_row(self, i: int, scene: NavScene) -> None:
        arena = self._scene_arena(scene)
        ob = self._ob
        m = len(scene.obstacles)
        self._clear_slots(0, i)
        if m:
            ob.cx[:m, i] = scene.centers[:, 0]
            ob.cy[:m, i] = scene.centers[:, 1]
            ob.radius[:m, i] = scene.inflated_radii
            ob.r2[:m, i] = ob.radius[:m, i] * ob.radius[:m, i]
            ob.mask[:m, i] = True
            self._raw[:m, i] = scene.radii
        self._set_arena([i], arena[0], arena[1], scene.robot_radius)
        self._d[i] = scene.repulsion.d
        self._goal[i] = scene.goal
        self._scenes[i] = scene
        if scene.start is not None:
            self._q[i] = check_start(scene.start, scene, arena, "scene.start")

    def _load_layouts(self, rows: list[int], layouts: list[Layout]) -> None:
        """Random scenes into ``rows`` (the arena and zones, the same for every random scene, are set by
        :meth:`_use_scene`)."""
        spec = self.config.random_scenes
        ob = self._ob
        m = spec.num_obstacles
        idx = np.asarray(rows, dtype=np.intp)
        if m:
            centers = np.array([lay.centers for lay in layouts], dtype=np.float64).reshape(len(rows), m, 2)
            radii = np.array([lay.radii for lay in layouts], dtype=np.float64).reshape(len(rows), m)
            inflated = radii.T + spec.robot_radius
            ob.cx[:m, idx] = centers[:, :, 0].T
            ob.cy[:m, idx] = centers[:, :, 1].T
            ob.radius[:m, idx] = inflated
            ob.r2[:m, idx] = inflated * inflated
            ob.mask[:m, idx] = True
            self._raw[:m, idx] = radii.T
        if m < ob.cx.shape[0]:
            self._clear_slots(m, idx)
        for i, lay in zip(rows, layouts):
            self._goal[i] = lay.goal
            self._q[i] = lay.start
            self._start0[i] = lay.start
            self._scenes[i] = None

    def _reset_rows(self, rows: NDArray[np.intp], given: list[NavScene] | None = None) -> None:
        """Start the next episode of ``rows``: drawn from each row's generator, or (``given``, one scene with a
        start per row of ``rows``) the episodes given."""
        fixed = self._fixed_scene
        ids = rows.tolist()
        if fixed is None:
            spec = self.config.random_scenes
            if given is None:
                layouts = [sample_layout(self._rng(i), spec) for i in ids]
            else:
                layouts = [Layout(s.centers.tolist(), s.radii.tolist(), s.goal, s.start) for s in given]  # type: ignore[arg-type]
            self._load_layouts(ids, layouts)
            if given is not None:
                for i, s in zip(ids, given):
                    self._scenes[i] = s
        else:
            arena = self._scene_arena(fixed)
            for k, i in enumerate(ids):
                loaded = self._scenes[i] is not fixed
                if loaded:
                    self._load_scene_row(i, fixed)
                if given is not None:
                    self._q[i] = check_start(given[k].start, fixed, arena, "options['episodes']")
                elif fixed.start is None:
                    self._q[i] = check_start(sample_start(self._rng(i), fixed, arena), fixed, arena)
                elif not loaded:
                    self._q[i] = fixed.start
        self._steps[rows] = 0
        if self.config.progress_metric == "geodesic":
            self._solve_geodesic(rows)

    def _solve_geodesic(self, rows: NDArray[np.intp]) -> None:
        """Geodesic distance fields of the scenes now in ``rows`` (a fixed scene is solved once)."""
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
            m = ob.mask[:, i]
            centers = np.stack((ob.cx[m, i], ob.cy[m, i]), axis=1)
            fields[i] = grid.field(centers, ob.radius[m, i], self._goal[i])
            if fixed is not None:
                self._geo_fixed = (fixed, fields[i].copy())

    def _progress_distance(self, q: NDArray[np.float64], dist: NDArray[np.float64]) -> NDArray[np.float64]:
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
            m = self.config.random_scenes.num_obstacles
            ob = self._ob
            centers = list(zip(ob.cx[:m, i].tolist(), ob.cy[:m, i].tolist()))
            goal, start = self._goal[i].tolist(), self._start0[i].tolist()
            layout = Layout(centers, self._raw[:m, i].tolist(), (goal[0], goal[1]), (start[0], start[1]))
            scene = self._scenes[i] = layout_scene(layout, self.config.random_scenes)
        return scene

    @property
    def positions(self) -> NDArray[np.float64]:
        """Robot positions, shape ``(B, 2)`` (a copy)."""
        return self._q.copy()

    # -- step ------------------------------------------------------------------------------------------------
    def _sense_v0(self, q: NDArray[np.float64], rel: Relative) -> Sensed:
        return sense(q, self._goal, self._ob, self.sensing_range, self.layout, rel)

    def _move_v0(self, q: NDArray[np.float64], delta: NDArray[np.float64]) -> Any:
        """Collide, stay put where the disc would overlap, auto-reset, sense every slot."""
        ob = self._ob
        rel0 = self._rel
        alpha = sweep_fraction(q, delta, ob, rel0)
        collided = alpha < 1.0
        new = q + delta
        if collided.any():  # those rows move the backed-off fraction (q + delta exactly elsewhere)
            hit = np.flatnonzero(collided)
            d = delta[hit]
            frac = pipeline.back_off(alpha[hit], d[:, 0], d[:, 1], np)
            new[hit] = q[hit] + frac[:, None] * d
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
            for whole, part in zip(rel, offsets(new[rows], ob.cx[:, rows], ob.cy[:, rows])):
                whole[:, rows] = part
        self._rel = rel
        return new, collided, resetting, self._sense_v0(new, rel)

    def _infos(
        self,
        terms: dict[str, NDArray[np.float64]],
        success: NDArray[np.bool_],
        collision: NDArray[np.bool_],
        dist: NDArray[np.float64],
        clear: NDArray[np.float64],
    ) -> dict[str, Any]:
        ones = iter(np.ones((len(REWARD_TERMS) + 5, self.num_envs), dtype=bool))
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
        }

    def _add_gains(self, infos: dict[str, Any], rows: NDArray[np.intp]) -> dict[str, Any]:
        """``infos["gains"]`` for the rows that started an episode (nothing when none did or none is asked)."""
        return self._gains.batched(infos, rows, self.num_envs, self.scene_at, self._fixed_scene is not None)

    # -- gymnasium API ---------------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        n = self.num_envs
        seeds, options, rows = batched_reset_request(seed, options, RESET_KEYS, n, self._started)
        if is_int(seed):
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])  # the first row's seed, int(seed)
        for i, row_seed in enumerate(seeds):
            if row_seed is not None:
                self._rngs[i], _ = seeding.np_random(row_seed)
        if "scene" in options:
            new = None if options["scene"] is None else nav_scene(options["scene"])
            if new is None:
                check_random_scenes(self.config, self.sensing_range, self.position_bound)
            else:
                self._scene_arena(new)
            self._fixed_scene = new
            self._scenes = [None] * n
            self._use_scene(new)
        given = None
        if "episodes" in options:
            given = check_episodes(options["episodes"], rows, self._fixed_scene, self.config, self._scene_arena)
        self._reset_rows(rows, given)
        self._started = True
        self._autoreset[rows] = False
        self._rel = relative(self._q, self._ob)
        s = self._sense_v0(self._q, self._rel)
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
        a = checked_actions(actions, self.num_envs)
        ax, ay = pipeline.saturate(a[:, 0], a[:, 1], np)
        dx, dy = pipeline.displacement(ax, ay, self._step_len)
        new, collided, resetting, s = self._move_v0(self._q, np.stack((dx, dy), axis=1))
        pdist = self._progress_distance(new, s.distance)
        terms, reward, success, terminated, truncated = rows_outcome(
            self.config, self._pdist, pdist, s.distance, collided, resetting, self._steps, self.max_episode_steps
        )
        self._dist = s.distance
        self._pdist = pdist
        self._autoreset = terminated | truncated
        infos = self._infos(terms, success, collided, s.distance.copy(), s.clearance)
        return s.obs, reward, terminated, truncated, self._add_gains(infos, np.flatnonzero(resetting))

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (no worker processes, no window)."""

    def __getstate__(self) -> dict[str, Any]:
        return self.__dict__.copy()

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
