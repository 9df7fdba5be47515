"""The native batched RantzerNav: ``B`` robots stepped together in numpy (``gymnasium.vector.VectorEnv``).

Episodes are drawn by one sampler (:mod:`rantzer_envs.scenes.sampling`) and every engine plays the episode it
is given. Row ``i`` is seeded with ``seed + i`` and plays the episodes (random scenes, random starts) drawn from
its own generator (drawn ahead, many rows in one pass; its ``k``-th episode is the ``k``-th draw, whoever resets
with it), as a single env seeded alike does; ``reset(options={"episodes": [...]})`` gives each reset row an
episode (a scene with its start) to play instead. Rows are auto-reset on the step after they end
(``AutoresetMode.NEXT_STEP``). The step is the single env's pipeline (:mod:`rantzer_envs.envs.nav.pipeline`) on
arrays; only the collision backend differs: the exact circle sweep of :mod:`rantzer_envs.world.contact`
instead of pymunk (tested to agree). ``version=0`` builds the frozen
:class:`~rantzer_envs.envs.nav.legacy_v0.vector.RantzerNavV0VectorEnv`.

The class is split by responsibility: this module holds the Gymnasium API (construction, ``reset``,
``step``, the infos); :mod:`~rantzer_envs.envs.nav.vector_rows` the obstacle storage and the row resets
(per-row slot tables for random and small scenes, a shared
:class:`~rantzer_envs.scenes.spatial.ObstacleIndex` for a large fixed scene, so the cost does not grow
with ``M``); :mod:`~rantzer_envs.envs.nav.vector_motion` the collision backend, the auto-reset inside the
step and the sensing. The candidates gathered at the end of a step serve the next step's sweep.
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
from rantzer_envs.envs.nav.compiled import compiled_placer, compiled_search
from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.envs.nav.gains import GainReporter
from rantzer_envs.envs.nav.geodesic import GeodesicGrid
from rantzer_envs.envs.nav.layout import make_layout
from rantzer_envs.envs.nav.pipeline import REWARD_TERMS
from rantzer_envs.envs.nav.scene_checks import (
    check_episodes,
    check_random_scenes,
    resolve_sensing,
    validate_scene_kwargs,
)
from rantzer_envs.envs.nav.single import SceneSpec
from rantzer_envs.envs.nav.vector_fast import NavFastStep, compiled_kernels, resolve_kernels
from rantzer_envs.envs.nav.vector_motion import StepParts
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.scenes.sampling import FreeSpace
from rantzer_envs.scenes.spatial import ObstacleIndex
from rantzer_envs.validation import as_int, is_int
from rantzer_envs.world.candidates import SlotCandidates
from rantzer_envs.world.contact import geometry
from rantzer_envs.world.lidar import ray_angles

#: The keys of the batched env's ``reset(options=...)``.
RESET_KEYS = ("scene", "reset_mask", "episodes")


class RantzerNavVectorEnv(NavFastStep, VectorEnv):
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
    kernels : {"auto", "numba", "numpy"}
        What version 1 in table mode steps on: ``"numba"`` compiles the step into one loop over the robots
        (the optional extra ``pip install rantzer_envs[fast]``; the same results as numpy, about 2.6x
        faster at ``B = 4096``), ``"numpy"`` the numpy kernels, ``"auto"`` (default) numba when it can be
        imported. Version 0 and the lidar mode step on numpy and accept only ``"auto"`` or ``"numpy"``. The
        attribute ``kernels`` says which was chosen.
    **kwargs
        :class:`~rantzer_envs.envs.nav.config.NavConfig` fields (version 0: table observations only).

    Notes
    -----
    ``reset(options={"scene": ...})`` switches every row; ``reset(options={"reset_mask": mask})`` resets only
    the rows where ``mask`` is True (as Gymnasium's ``SyncVectorEnv``), returning the whole batch;
    ``reset(options={"episodes": scenes})`` plays the given episodes, one ``NavScene`` with a start per reset
    row (a scene of ``random_scenes``, or the env's fixed scene with a start), the rows' own draws kept for
    their next episodes (the bench gives every engine its suite's episodes this way). :meth:`scene_at`
    returns row ``i``'s current scene. With ``report_gains``, the infos of a reset and of every step that
    auto-resets rows carry ``info["gains"][name]`` ``(B,)`` with the mask
    ``info["gains"]["_" + name]`` of the rows that started a new episode (as ``SyncVectorEnv`` batches the
    single env's reset info), so a policy takes each row's gains from the infos
    (``AnalyticNavPolicy.update_gains``) and never asks which scene a row holds.
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __new__(cls, *args: Any, **kwargs: Any) -> RantzerNavVectorEnv:
        """``version=0`` builds the frozen :class:`~rantzer_envs.envs.nav.legacy_v0.vector.RantzerNavV0VectorEnv`."""
        if cls is RantzerNavVectorEnv and is_int(kwargs.get("version")) and kwargs["version"] == 0:
            from rantzer_envs.envs.nav.legacy_v0.vector import RantzerNavV0VectorEnv

            return super().__new__(RantzerNavV0VectorEnv)
        return super().__new__(cls)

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
        self.config = cfg = NavConfig.from_kwargs(**kwargs)
        if cfg.version != 1:
            raise ValueError(f"version={cfg.version!r}: RantzerNavVectorEnv builds version 1 (0 is the legacy env)")
        self.version = cfg.version
        chosen = resolve_kernels(kernels)
        if cfg.observation_mode != "table":
            if kernels == "numba":
                raise ValueError(
                    "kernels='numba': the compiled step covers table observations only (this env: "
                    f"observation_mode={cfg.observation_mode!r}); pass kernels='auto' or 'numpy'"
                )
            chosen = "numpy"
        self.kernels = chosen
        self._fast = compiled_kernels() if chosen == "numba" else None
        # random scenes: no point in more active zones than the table holds
        self._max_active = cfg.max_obstacles if cfg.observation_mode == "table" else None
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        fixed = None if scene is None else nav_scene(scene)
        validate_scene_kwargs(cfg, fixed)
        self.sensing_range, self.position_bound = resolve_sensing(cfg, fixed)
        self.lidar_range = cfg.lidar_range if cfg.lidar_range is not None else self.sensing_range
        self.layout = make_layout(cfg)
        self.single_observation_space = self.layout.observation_space(
            self.position_bound, self.sensing_range, self.lidar_range, local=True
        )
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._fixed_scene = fixed
        self._checked: tuple[NavScene, Any] | None = None
        self._start_space: tuple[NavScene, FreeSpace] | None = None  # where a fixed scene's random starts lie
        if fixed is not None:
            self._scene_arena(fixed)
        self._step_len = cfg.v_max * cfg.dt
        n = num_envs
        self._q = np.zeros((n, 2))
        self._goal = np.zeros((n, 2))
        self._angles = ray_angles(cfg.num_rays)
        self._count = np.zeros(n, dtype=np.int64)
        self._gains = GainReporter(cfg.report_gains)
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
        # every "_name" mask is all True: rows of one array (distinct objects, one allocation)
        ones = iter(np.ones((len(REWARD_TERMS) + 6, n), dtype=bool))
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
            "num_sensed": self._count.copy(),
            "_num_sensed": next(ones),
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
                self._stocked[i] = False  # its next episode is drawn from the new generator
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"options={options!r}: must be a dict or None")
        unknown = sorted(set(map(str, options)) - set(RESET_KEYS))
        if unknown:
            raise ValueError(f"options: unknown key(s) {unknown}; the batched env accepts only {list(RESET_KEYS)}")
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
        given = None
        if "episodes" in options:
            given = check_episodes(options["episodes"], rows, self._fixed_scene, self.config, self._scene_arena)
        self._reset_rows(rows, given)
        self._started = True
        self._autoreset[rows] = False
        if self._slots_of is not None:
            self._slots_of.update(self._q)
        self._geo = geometry(self._q, self._discs)
        s = self._sense_local(self._q)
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
        if self._compiled_step_applies():
            return self._finish_step(self._step_compiled(actions))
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
        new, collided, resetting, s = self._move_local(self._q, delta)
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
        started = np.flatnonzero(resetting)
        parts = StepParts(
            s.obs, reward, terminated, truncated, terms, success, collided, s.distance, pdist, s.clearance, started
        )
        return self._finish_step(parts)

    def _finish_step(
        self, p: StepParts
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """The end of every step (numpy or compiled): keep the distances and the rows to auto-reset, the infos."""
        self._dist = p.distance
        self._pdist = p.progress_distance
        self._autoreset = p.terminated | p.truncated
        infos = self._infos(p.terms, p.success, p.collided, p.distance.copy(), p.clearance)
        return p.obs, p.reward, p.terminated, p.truncated, self._add_gains(infos, p.started)

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (no worker processes, no window)."""
