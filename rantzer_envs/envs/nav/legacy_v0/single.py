"""RantzerNav-v0, the single env (frozen): every obstacle in the table, sensed by centre distance, no walls.

``RantzerNavEnv(version=0)`` and ``gymnasium.make("RantzerNav-v0")`` build :class:`RantzerNavV0Env`. It keeps the
first release's observations, rewards, flags and its own random draws (:mod:`.sampler`), pinned by
``tests/envs/fixtures/nav_v0_rollouts.npz``; the step pipeline (:mod:`rantzer_envs.envs.nav.pipeline`), the
pymunk sweep, the layout and the scene checks are the shared ones. Its documentation is
:class:`~rantzer_envs.envs.nav.single.RantzerNavEnv`'s (the ``RantzerNav-v0`` paragraphs).
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from rantzer_envs.envs.nav import pipeline
from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.envs.nav.layout import make_layout
from rantzer_envs.envs.nav.legacy_v0.sampler import Layout, layout_scene, sample_layout, sample_start
from rantzer_envs.envs.nav.scene_checks import (
    Arena,
    check_scene,
    resolve_sensing,
    validate_scene_kwargs,
)
from rantzer_envs.envs.nav.single import ObsType, RantzerNavEnv, SceneSpec
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.world.lidar import ray_angles
from rantzer_envs.world.pymunk_world import World
from rantzer_envs.world.scalar import SCALAR
from rantzer_envs.world.walls import wall_clearance


def v0_config(kwargs: dict[str, Any]) -> NavConfig:
    """The config of a version 0 env (``version`` must be absent or 0)."""
    if kwargs.get("version", 0) != 0:
        raise ValueError(f"version={kwargs['version']!r}: the legacy env is version 0; use RantzerNavEnv for 1")
    return NavConfig.from_kwargs(**{**kwargs, "version": 0})


class RantzerNavV0Env(RantzerNavEnv):
    """``RantzerNav-v0`` (see the module docstring and :class:`~rantzer_envs.envs.nav.single.RantzerNavEnv`)."""

    def __init__(self, scene: SceneSpec = None, render_mode: str | None = None, **kwargs: Any) -> None:
        self.config = cfg = v0_config(kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: must be None or one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / cfg.dt))}
        fixed = None if scene is None else nav_scene(scene)
        validate_scene_kwargs(cfg, fixed)
        self.sensing_range, self.position_bound = resolve_sensing(cfg, fixed)
        self.lidar_range = cfg.lidar_range if cfg.lidar_range is not None else self.sensing_range
        self.version = 0
        self.layout = make_layout(cfg)
        self.observation_space: gym.spaces.Box = self.layout.observation_space(
            self.position_bound, self.sensing_range, self.lidar_range, local=False
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._fixed_scene = fixed
        self._step_len = cfg.v_max * cfg.dt
        self._s2 = self.sensing_range * self.sensing_range
        self._angles = ray_angles(cfg.num_rays)
        self._rays = np.stack([np.cos(self._angles), np.sin(self._angles)], axis=1)
        self._world_spec: tuple[Any, Any, float, Arena] | None = None
        self._layout: Layout | None = None
        self._kin = None  # holonomic only
        self._count = 0
        self._start_state(fixed)

    # -- scene -----------------------------------------------------------------------------------------------
    def _set_scene(self, scene: NavScene) -> None:
        arena = check_scene(scene, self.config, self.sensing_range, self.position_bound)
        self._load_v0(
            scene.centers.tolist(), scene.radii.tolist(), scene.robot_radius, arena, scene.goal, scene.repulsion.d
        )
        self._scene = scene
        self._layout = None
        if self._renderer is not None:
            self._renderer.set_scene(scene, self._arena)

    def _set_layout(self, layout: Layout) -> None:
        spec = self.config.random_scenes
        self._load_v0(layout.centers, layout.radii, spec.robot_radius, spec.arena, layout.goal, spec.repulsion.d)
        self._scene = None
        self._layout = layout
        if self._renderer is not None:
            self._renderer.set_scene(self.scene, self._arena)

    def _load_v0(self, centers: list, radii: list, rho: float, arena: Arena, goal: Any, d: float) -> None:
        self._arena = arena
        self._world_spec = (centers, radii, rho, arena)
        self._world = World(centers, radii, rho, 1, arena)
        self._obstacles = [(cx, cy, r + rho, (r + rho) * (r + rho)) for (cx, cy), r in zip(centers, radii)]
        self._gx, self._gy = goal
        self._rho = rho
        self._d = d
        if self.config.progress_metric == "geodesic":
            inflated = [r + rho for r in radii]
            self._geodesic_field(arena, np.asarray(centers, dtype=np.float64).reshape(-1, 2), inflated, goal)

    @property
    def scene(self) -> NavScene | None:
        """The current scene (None before the first reset of an env with random scenes)."""
        if self._scene is None and self._layout is not None:
            self._scene = layout_scene(self._layout, self.config.random_scenes)
        return self._scene

    # -- sensing ---------------------------------------------------------------------------------------------
    def _sense(self, x: float, y: float) -> tuple[ObsType, float, float, bool]:
        """Observation, goal distance, clearance, and whether the disc at ``(x, y)`` overlaps anything."""
        (x0, y0), (x1, y1) = self._arena
        clear = wall_clearance(x, y, x0, y0, x1, y1, self._rho, SCALAR)
        inside = clear <= 0.0
        gx = self._gx - x
        gy = self._gy - y
        s2 = self._s2
        rows = []
        sqrt = math.sqrt
        for k, (cx, cy, r, r2) in enumerate(self._obstacles):
            ox = cx - x
            oy = cy - y
            d2 = ox * ox + oy * oy
            if d2 <= r2:
                inside = True
            c = sqrt(d2) - r
            if c < clear:
                clear = c
            if d2 <= s2:
                rows.append((d2, k, ox, oy, r))
        if self.layout.mode == "table":
            rows.sort()
            obs = self.layout.encode_xy(gx, gy, [(ox, oy, r) for _, _, ox, oy, r in rows])
        else:
            assert self._world is not None
            obs = self.layout.encode_xy(
                gx, gy, lidar=self._world.ray_cast((x, y), self._rays, self.lidar_range).tolist()
            )
        return obs, sqrt(gx * gx + gy * gy), clear, inside

    def _info(self, terms: dict[str, float], success: bool, collision: bool, dist: float, clear: float) -> dict:
        info = super()._info(terms, success, collision, dist, clear)
        del info["num_sensed"]  # version 0 does not report it
        return info

    # -- the v1 env's reset, with the first release's draws --------------------------------------------------
    def _draw_scene(self) -> None:
        self._set_layout(sample_layout(self.np_random, self.config.random_scenes))

    def _drawn_start(self) -> tuple[float, float] | None:
        return None if self._layout is None else self._layout.start

    def _free_start(self, scene: NavScene) -> tuple[float, float]:
        return sample_start(self.np_random, scene, self._arena)

    def step(self, action: object) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._world is None:
            raise RuntimeError("RantzerNav: call reset() before step()")
        ax, ay = pipeline.saturate(*self._action_xy(action), SCALAR)
        dx, dy = pipeline.displacement(ax, ay, self._step_len)
        x, y = self._x, self._y
        collided = False
        frac = 1.0
        if dx != 0.0 or dy != 0.0:  # pymunk's swept query at every step
            alpha = self._world.sweep_static_xy(x, y, dx, dy)
            if alpha < 1.0:
                collided = True
                frac = pipeline.back_off(alpha, dx, dy, SCALAR)
        return self._finish(x + frac * dx, y + frac * dy, collided)  # the v1 env's: sense, outcome, rewards

    # -- pickling: the pymunk world and the renderer are rebuilt ---------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_world"] = None
        state["_renderer"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self._world_spec is not None:
            self._world = World(*self._world_spec[:3], 1, self._world_spec[3])
            self._world.place_robot_xy(0, self._x, self._y)
