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

The env is one class that owns its parts: :attr:`RantzerNavVectorEnv.rows`, the rows' state
(:class:`~rantzer_envs.envs.nav.vector_rows.NavRows`: positions, goals, obstacle storage, scenes, resets; per-row
slot tables for random and small scenes, a shared :class:`~rantzer_envs.scenes.spatial.ObstacleIndex` for a large
fixed scene, so the cost does not grow with ``M``), and :attr:`RantzerNavVectorEnv.stepper`, the step that
moves them (:class:`~rantzer_envs.envs.nav.vector_motion.NumpyStep`, or its compiled twin
:class:`~rantzer_envs.envs.nav.vector_fast.CompiledStep`: the collision backend, the auto-reset inside the step
and the sensing). This module holds the Gymnasium API (construction, ``reset``, ``step``, the infos). The
candidates gathered at the end of a step serve the next step's sweep.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.envs.nav.gains import GainReporter
from rantzer_envs.envs.nav.layout import make_layout
from rantzer_envs.envs.nav.pipeline import REWARD_TERMS
from rantzer_envs.envs.nav.scene_checks import (
    batched_reset_request,
    check_episodes,
    check_random_scenes,
    resolve_sensing,
    validate_scene_kwargs,
)
from rantzer_envs.envs.nav.single import SceneSpec
from rantzer_envs.envs.nav.vector_fast import CompiledStep, compiled_kernels, resolve_kernels
from rantzer_envs.envs.nav.vector_motion import NumpyStep
from rantzer_envs.envs.nav.vector_rows import NavRows
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.validation import as_int, is_int
from rantzer_envs.world.contact import geometry

#: The keys of the batched env's ``reset(options=...)``.
RESET_KEYS = ("scene", "reset_mask", "episodes")

#: The frozen version 0 env, loaded by its entry point when ``version=0`` is asked for (as Gymnasium loads a
#: registered id), so that no version 1 module imports the legacy package.
LEGACY_ENTRY_POINT = "rantzer_envs.envs.nav.legacy_v0.vector:RantzerNavV0VectorEnv"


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
            legacy: type = load_env_creator(LEGACY_ENTRY_POINT)  # type: ignore[assignment]
            return super().__new__(legacy)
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
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        fixed = None if scene is None else nav_scene(scene)
        validate_scene_kwargs(cfg, fixed)
        self.sensing_range, self.position_bound = resolve_sensing(cfg, fixed)
        self.lidar_range = cfg.lidar_range if cfg.lidar_range is not None else self.sensing_range
        self.layout = make_layout(cfg)
        # a unicycle's frame rotates the offsets: a component may reach sqrt(2) times the world box's bound
        bound = self.position_bound if cfg.kinematics == "holonomic" else math.sqrt(2.0) * self.position_bound
        self.single_observation_space = self.layout.observation_space(
            bound, self.sensing_range, self.lidar_range, local=True
        )
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._gains = GainReporter(cfg.report_gains)
        fast = compiled_kernels() if chosen == "numba" else None
        #: the rows' state (positions, obstacle storage, scenes, resets) and the step that moves them
        self.rows = NavRows(cfg, num_envs, fixed, self.sensing_range, self.position_bound, self.lidar_range, fast)
        self.stepper = self._make_stepper(fast)

    def _make_stepper(self, fast: ModuleType | None) -> NumpyStep:
        if fast is None:
            return NumpyStep(self.rows, self.layout, self.max_episode_steps)
        return CompiledStep(self.rows, self.layout, self.max_episode_steps, fast)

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
        out = {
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
            "num_sensed": self.rows._count.copy(),
            "_num_sensed": next(ones),
        }
        if self.rows._kin is not None:
            out["heading"] = self.rows._theta.copy()
            out["_heading"] = np.ones(n, dtype=bool)
        return out

    def _add_gains(self, infos: dict[str, Any], rows: NDArray[np.intp]) -> dict[str, Any]:
        """``infos["gains"]`` for the rows that started an episode (nothing when none did or none is asked)."""
        return self._gains.batched(infos, rows, self.num_envs, self.scene_at, self.rows._fixed_scene is not None)

    # -- gymnasium API ---------------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        n = self.num_envs
        r = self.rows
        seeds, options, rows = batched_reset_request(seed, options, RESET_KEYS, n, r._started)
        if is_int(seed):
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])  # the first row's seed, int(seed)
        for i, row_seed in enumerate(seeds):
            if row_seed is not None:
                r._rngs[i], _ = seeding.np_random(row_seed)
                r._stocked[i] = False  # its next episode is drawn from the new generator
        if "scene" in options:
            new = None if options["scene"] is None else nav_scene(options["scene"])
            if new is None:
                check_random_scenes(self.config, self.sensing_range, self.position_bound)
            else:
                r._scene_arena(new)
            r._fixed_scene = new
            r._scenes = [None] * n
            r._use_scene(new)
        given = None
        if "episodes" in options:
            given = check_episodes(options["episodes"], rows, r._fixed_scene, self.config, r._scene_arena)
        r._reset_rows(rows, given)
        r._started = True
        r._autoreset[rows] = False
        if r._slots_of is not None:
            r._slots_of.update(r._q)
        r._geo = geometry(r._q, r._discs)
        s = self.stepper.sense(r._q)
        r._dist = s.distance
        r._pdist = r._progress_distance(r._q, s.distance)
        zeros = {name: np.zeros(n) for name in REWARD_TERMS}
        no = np.zeros(n, dtype=bool)
        return s.obs, self._add_gains(self._infos(zeros, no, no.copy(), s.distance.copy(), s.clearance), rows)

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if not self.rows._started:
            raise RuntimeError("RantzerNavVectorEnv: call reset() before step()")
        p = self.stepper.step(actions)
        r = self.rows
        r._dist = p.distance
        r._pdist = p.progress_distance
        r._autoreset = p.terminated | p.truncated
        infos = self._infos(p.terms, p.success, p.collided, p.distance.copy(), p.clearance)
        return p.obs, p.reward, p.terminated, p.truncated, self._add_gains(infos, p.started)

    def scene_at(self, i: int) -> NavScene:
        """The current scene of row ``i`` (built on demand for random scenes)."""
        return self.rows.scene_at(i)

    @property
    def positions(self) -> NDArray[np.float64]:
        """Robot positions, shape ``(B, 2)`` (a copy)."""
        return self.rows._q.copy()

    @property
    def headings(self) -> NDArray[np.float64]:
        """Robot headings ``theta`` (rad), shape ``(B,)`` (a copy; zeros for holonomic robots)."""
        return self.rows._theta.copy()

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (no worker processes, no window)."""

    # -- pickling: the compiled kernels are found again (or the env continues on numpy, the same results) ----
    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        fast = compiled_kernels() if self.kernels == "numba" else None
        if fast is None:
            self.kernels = "numpy"
        self.rows._fast = fast
        self.stepper = self._make_stepper(fast)
