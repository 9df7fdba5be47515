"""RantzerNav-v1 and -v0: a single disc robot steering to a goal among circular obstacles on a pymunk world."""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator
from numpy.typing import NDArray

from rantzer_envs.core.kinematics import unicycle_motion_trig_xy
from rantzer_envs.envs.nav import pipeline
from rantzer_envs.envs.nav.compiled import compiled_free_search, compiled_placer, compiled_search
from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.envs.nav.gains import GainReporter
from rantzer_envs.envs.nav.geodesic import GeodesicGrid
from rantzer_envs.envs.nav.heading import frame_pairs, to_robot_frame_trig_xy
from rantzer_envs.envs.nav.layout import make_layout
from rantzer_envs.envs.nav.scene_checks import (
    Arena,
    check_random_scenes,
    check_reset_options,
    check_scene,
    check_start,
    resolve_sensing,
    validate_scene_kwargs,
)
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.scenes.sampling import FreeSpace, SceneDraws, draw_free_points, draw_scenes, scene_free_space
from rantzer_envs.scenes.spatial import ObstacleIndex
from rantzer_envs.validation import is_int
from rantzer_envs.world.contact import arc_contact_time_xy
from rantzer_envs.world.lidar import lidar, ray_angles
from rantzer_envs.world.pymunk_world import CONTACT_SKIN, World
from rantzer_envs.world.scalar import SCALAR
from rantzer_envs.world.sensing import sense_local_xy, sense_table_xy
from rantzer_envs.world.walls import wall_clearance

ObsType = NDArray[np.float32]
SceneSpec = str | Path | NavScene | None
RESET_OPTIONS = ("scene", "start")
TRAIL_LIMIT = 10_000
#: Version 1: scenes with at most this many obstacles are scanned whole (cheaper than a spatial query);
#: larger ones are queried through pymunk's spatial index, so the step cost does not grow with ``M``.
SCAN_LIMIT = 32
#: Version 1 random scenes above :data:`SCAN_LIMIT` obstacles: the pymunk world holds only the obstacles within this
#: many step lengths (and at least :data:`WINDOW_MIN`) of where it was built, and is rebuilt when the robot
#: has moved half of that away; so a reset does not build thousands of shapes.
WINDOW_STEPS = 4.0
WINDOW_MIN = 1.0
#: Likewise the sensing index of those scenes: the obstacles within reach of a window of at least twice the
#: sensing range (and this many step lengths), rebuilt when the robot has moved half of it away.
INDEX_STEPS = 64.0
#: Relative growth of the sensing window's reach over half its side (absorbs the rounding of its box).
WINDOW_SLACK = 1e-6
_PI, _TAU = math.pi, 2.0 * math.pi  # a unicycle's heading wrap, without the attribute look-ups

#: The frozen version 0 env, loaded by its entry point when ``version=0`` is asked for (as Gymnasium loads a
#: registered id), so that no version 1 module imports the legacy package.
LEGACY_ENTRY_POINT = "rantzer_envs.envs.nav.legacy_v0.single:RantzerNavV0Env"


class RantzerNavEnv(gym.Env[ObsType, NDArray[np.float32]]):
    """Navigate a disc robot ``q' = u`` to a goal among circular obstacles (Dimarogonas & Kyriakopoulos).

    ## Description

    The paper's single-robot task (see docs/theory.md, "The model"): a robot at ``q`` in the plane moves
    with the commanded velocity to the goal ``q*`` while avoiding ``M`` disjoint circular obstacles inside an
    arena with walls. Motion is resolved on a pymunk world by a swept query per step, so no step tunnels
    through an obstacle: a motion that would touch an obstacle or wall stops just before contact and ends the
    episode. The paper's analytic controller ``u = -grad phi`` is
    :class:`rantzer_envs.policies.analytic_nav.AnalyticNavPolicy`. ``RantzerNav-v1`` senses locally, as the
    paper's robot does: a scene may hold any number of obstacles (thousands, e.g. the ``"forest"`` preset)
    and the step cost does not grow with it.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``: the velocity command in units of ``v_max``. The velocity is
    ``v_max * a`` norm-saturated to ``|v| <= v_max`` (saturation keeps the direction, so flow lines of the
    analytic controller are kept); out-of-range finite actions are first clipped to the action space
    (each component to ``[-1, 1]``, as Gymnasium envs do), then saturated.
    The velocity is held for ``dt`` (zero-order hold). NaN/inf or a shape other than ``(2,)`` raise
    ``ValueError``.

    ``kinematics="unicycle"`` (version 1, table mode; single and batched env, numpy and numba kernels, the
    same results): the action is ``(v, omega)`` in units of
    ``(v_max, omega_max)``, each clipped to ``[-1, 1]`` (``v`` to ``[0, 1]`` with ``forward_only``; the
    change per step clipped by ``accel_max dt``, ``alpha_max dt``). ``kinematics="diff_drive"``: the wheel
    speeds ``(v_l, v_r)`` in units of ``v_max``, i.e. ``v = (v_r + v_l) / 2``, ``omega = (v_r - v_l) /
    wheel_base``. The command is held along the exact arc up to the first contact (see
    docs/theory.md, "Robots that cannot move sideways"); the heading is drawn uniformly at each reset, after
    the episode's scene and start, from the env's generator (``env.heading``, ``info["heading"]``; the batched
    env's ``headings`` and ``info["heading"]``).

    ## Observation Space

    ``Box(float32)``, layout :class:`~rantzer_envs.envs.nav.layout.NavObservationLayout` (``env.layout``:
    its ``decode`` names the fields; it carries the observation mode, so a consumer of the table refuses a
    lidar vector of the same size). Table mode (default, ``K = max_obstacles = 8``), ``RantzerNav-v1``:
    ``2 + 4K + 12`` entries:

    | Index              | Observation                                                    | Min   | Max   |
    |--------------------|----------------------------------------------------------------|-------|-------|
    | 0, 1               | goal relative position ``q* - q``                              | -L    | L     |
    | 2 + 4k, 3 + 4k     | k-th nearest sensed obstacle centre ``q_o - q``                | -L    | L     |
    | 4 + 4k             | its radius inflated by the robot radius ``R_o``                | 0     | L     |
    | 5 + 4k             | valid flag (1 sensed, 0 padding row of zeros)                  | 0     | 1     |
    | 2 + 4K + 3w, +1    | offset ``p_w - q`` to the nearest point of wall ``w``          | -L    | L     |
    | 2 + 4K + 3w + 2    | its valid flag (1 when the robot disc is within ``s``)         | 0     | 1     |

    ``L`` is the arena side, ``s`` the sensing range. v1 senses an obstacle when its **surface** is within
    ``s`` (``|q - q_o| - R_o <= s``) and keeps the ``K`` nearest by that distance, nearest first; the scene
    may have any number of obstacles. Dropping the farthest is allowed only while every obstacle with active
    repulsion (``beta_o < d``) is kept; otherwise the step raises ``ValueError`` naming ``K``, the count and
    the position (a fixed scene whose active zones overlap more than ``K`` deep somewhere is rejected when
    loaded; random scenes are drawn so that they never do). Walls ``w = 0..3`` are ``x = x_min, x = x_max,
    y = y_min, y = y_max`` of the arena (a scene without an arena gets walls at its bounding box grown by
    ``arena_margin``, and those are observed). ``info["num_sensed"]`` is the number of obstacles in range
    before the truncation to ``K``.

    ``s`` defaults to ``max_o sqrt(d + R_o^2) + sensing_margin`` (it covers every active repulsion zone, see
    docs/theory.md, "The repulsive profile"); a smaller value is rejected.

    ``RantzerNav-v0`` (frozen, for checkpoints trained on it): ``2 + 4K`` entries, no wall rows, an obstacle
    is sensed when its **centre** is within ``s`` (bounds ``-s .. s``), and a scene with more than ``K``
    obstacles is rejected.

    With ``kinematics="unicycle"`` or ``"diff_drive"`` the layout is the same, but the goal, obstacle and wall
    offsets are in the robot's frame (rotated by ``-theta``: ``x`` ahead, ``y`` to the left), as the robot
    senses them, and their bounds are ``sqrt(2) L``.

    Lidar mode: ``[q* - q, num_rays ranges]``, rays cast from the robot centre to obstacle surfaces and walls
    (v1: the same numpy kernel as the batched env; v0: pymunk ray casts).

    ## Rewards

    A weighted sum of named terms (weights ``reward_weights``), each reported in ``info["reward_terms"]``:
    ``progress = w_p (d_prev - d)`` (decrease of the goal distance), ``time = -w_t`` per step,
    ``goal = w_g`` on success, ``collision = -w_c`` on collision. Defaults ``w = (1, 0.01, 10, 10)``.
    ``d`` is the straight-line distance by default; ``progress_metric="geodesic"`` makes it the length of
    the shortest path around the obstacles (computed on a grid at each new scene,
    :mod:`rantzer_envs.envs.nav.geodesic`), so that going around an obstacle is rewarded from its first step.

    ## Starting State

    The scene's start, else a uniform point of the arena outside every repulsion zone. With ``scene=None``
    every reset draws a new random scene (8 obstacles, some in narrow pairs) with its start and goal from
    ``np_random``. ``reset(options={"scene": ...})`` switches the scene (None: back to random scenes);
    ``options={"start": (x, y)}`` sets the start of this episode.

    ## Episode End

    1. Termination: the goal distance is ``<= goal_tolerance`` (``info["is_success"]``).
    2. Termination: the step's motion touched an obstacle or a wall (``info["collision"]``).
    3. Truncation: the time limit, ``max_episode_steps = 1000`` in the registered spec.

    ``info`` also holds ``distance`` (to the goal) and ``clearance`` (robot disc to the nearest surface;
    v1 caps it at the sensing range, the farthest the robot can tell). With ``report_gains=("paper",)``
    the reset's ``info["gains"]["paper"]`` is the paper gain ``1.1 M m1`` of the episode's scene
    (:mod:`rantzer_envs.envs.nav.gains`; ``AnalyticNavPolicy.update_gains`` takes it), so a policy never has
    to ask which scene the env holds. Other gain modes (the auditor's safe gain) are the policy's
    (:mod:`rantzer_envs.policies.gains`).

    ## Arguments

    ``gymnasium.make("RantzerNav-v1", scene=None, render_mode=None, **config)``: ``scene`` is a preset name
    (``"paper-fig1"``, ``"paper-fig1-narrow"``, ``"gap-trap"``, ``"forest"``), a scene file path or a
    ``NavScene``; ``render_mode`` ``"rgb_array"`` or ``"human"``; the remaining keywords are the fields of
    :class:`~rantzer_envs.envs.nav.config.NavConfig` (``dt=0.1, v_max=1.0, goal_tolerance=0.1,
    max_obstacles=8, sensing_range=None, observation_mode="table", reward_weights=..., random_scenes=...,
    heatmap_k_a=None, ...``). Invalid values raise ``ValueError`` naming the field. ``"RantzerNavFig1-v1"``
    is ``scene="paper-fig1", dt=0.05`` (the analytic policy's ``integrator="euler"`` mode, one sample of
    ``-grad phi`` per step, needs ``dt <= 0.05`` in the 0.1-wide gaps of Figure 1; its default
    ``integrator="flow"`` reaches the goal at ``dt=0.1`` too). The ids differ from their ``-v0`` twins only
    in ``version`` (the registered kwargs); a directly built ``RantzerNavEnv`` is version 1 unless
    ``version=0`` is passed.

    ``gymnasium.make_vec("RantzerNav-v1", num_envs=B, vectorization_mode="vector_entry_point", **kwargs)``
    builds the native batched :class:`~rantzer_envs.envs.nav.vector.RantzerNavVectorEnv` (numpy over ``B``
    robots, ``AutoresetMode.NEXT_STEP``; v1: table and lidar observations). Episodes are drawn by one sampler
    (:mod:`rantzer_envs.scenes.sampling`) and every engine plays the episode it is given: row ``i`` plays the
    episodes drawn from its own generator (seeded ``seed + i``), as a single env seeded alike does, and
    ``reset(options={"scene": episode})`` here, ``{"episodes": [...]}`` there, plays a given one (scene and start)
    with the same observations, rewards and flags. Both envs run one step pipeline
    (:mod:`rantzer_envs.envs.nav.pipeline`); only the collision backend differs (pymunk here, an exact numpy
    circle sweep there). With the optional extra ``pip install rantzer_envs[fast]`` (numba), v1 in table
    mode compiles that step into one loop over the robots (the batched env's ``kernels="auto"``, the default;
    ``kernels="numpy"`` keeps numpy): the same observations, rewards and flags, bit for bit, about 2.6x faster
    at ``B = 4096``; the first batched env of a fresh install compiles the loops (about 3 s, then cached).

    ## Version History

    * v1: local sensing (the ``K`` nearest obstacles whose surface is in range, any number of obstacles per
      scene, cost independent of it), the arena walls in the table observation (12 more entries),
      ``info["num_sensed"]``, lidar in the batched env, clearance capped at the sensing range, large worlds
      (``"forest"``, random scenes of thousands of obstacles).
    * ``report_gains`` (both versions, observations, rewards and flags unchanged): ``info["gains"]`` at reset
      (only ``"paper"`` since the gain choice moved to ``rantzer_envs.policies.gains``).
    * v0: initial version (every obstacle of the scene in the table, ``M <= K``; no walls), frozen with its own
      random draws in :mod:`rantzer_envs.envs.nav.legacy_v0` (``version=0`` builds it).
    """

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __new__(cls, *args: Any, **kwargs: Any) -> RantzerNavEnv:
        """``version=0`` builds the frozen :class:`~rantzer_envs.envs.nav.legacy_v0.single.RantzerNavV0Env`."""
        if cls is RantzerNavEnv and is_int(kwargs.get("version")) and kwargs["version"] == 0:
            legacy: type = load_env_creator(LEGACY_ENTRY_POINT)  # type: ignore[assignment]
            return super().__new__(legacy)
        return super().__new__(cls)

    def __init__(self, scene: SceneSpec = None, render_mode: str | None = None, **kwargs: Any) -> None:
        self.config = NavConfig.from_kwargs(**kwargs)
        if self.config.version != 1:
            raise ValueError(f"version={self.config.version!r}: RantzerNavEnv builds version 1 (0 is the legacy env)")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: must be None or one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / self.config.dt))}
        fixed = None if scene is None else nav_scene(scene)
        validate_scene_kwargs(self.config, fixed)
        self.sensing_range, self.position_bound = resolve_sensing(self.config, fixed)
        cfg = self.config
        self.lidar_range = cfg.lidar_range if cfg.lidar_range is not None else self.sensing_range
        self.version = cfg.version
        # random scenes: no point in more active zones than the table holds
        self._max_active = cfg.max_obstacles if cfg.observation_mode == "table" else None
        self.layout = make_layout(cfg)
        self._kin = cfg.robot_kinematics  # None: holonomic
        # the first index of each (dx, dy) pair the robot's frame rotates (None: holonomic, world frame), split
        # by the number m of sensed obstacle rows: the goal's, the m rows' and the walls' pairs, and the padding
        # rows' (zeros: to_robot_frame_xy sets their rotation without the arithmetic)
        self._pairs: list[tuple[list[int], list[int]]] | None = None
        if self._kin is not None:
            firsts = frame_pairs(self.layout)[:, 0].tolist()
            k = cfg.max_obstacles
            walls = firsts[1 + k :]
            self._pairs = [(firsts[: 1 + m] + walls, firsts[1 + m : 1 + k]) for m in range(k + 1)]
        self._limited = self._kin is not None and (self._kin.accel_max is not None or self._kin.alpha_max is not None)
        # the robot's frame rotates the offsets: a component may reach sqrt(2) times the world box's bound
        bound = self.position_bound if self._kin is None else math.sqrt(2.0) * self.position_bound
        self.observation_space: gym.spaces.Box = self.layout.observation_space(  # type: ignore[assignment]
            bound, self.sensing_range, self.lidar_range, local=True
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._fixed_scene = fixed
        self._step_len = cfg.v_max * cfg.dt
        self._angles = ray_angles(cfg.num_rays)
        self._table_k = cfg.max_obstacles if cfg.observation_mode == "table" else None
        self._count = 0
        self._world_at: tuple[float, float] | None = None  # where a windowed world was built (None: whole)
        self._window_world: World | None = None  # the world of the windows, its obstacles replaced as they move
        self._window = max(WINDOW_MIN, WINDOW_STEPS * cfg.v_max * cfg.dt)
        self._window_index = max(2.0 * self.sensing_range, INDEX_STEPS * cfg.v_max * cfg.dt)
        self._place = compiled_placer()  # the sampler's compiled twin (None: numpy), the same scenes
        self._search = compiled_search()
        self._draw: SceneDraws | None = None
        self._theta = 0.0  # the heading of a unicycle or diff-drive robot
        # its cosine and sine: computed at an episode's start, then carried by the steps' angle-addition
        # formulas (kinematics.unicycle_motion_trig_xy), as the batched env's rows carry theirs
        self._cos, self._sin = 1.0, 0.0
        self._command = (0.0, 0.0)  # its last (v, omega), for the acceleration limits
        self._clear = -math.inf  # the clearance at the robot (-inf: unknown, always sweep)
        # a motion is free when the clearance exceeds its length (<= v_max dt) by more than pymunk's rounding
        self._free_clearance = self._step_len + 1e-6
        self._start_state(fixed)

    def _start_state(self, fixed: NavScene | None) -> None:
        """The state of both versions before the first reset: no scene (then ``fixed`` loaded), the robot at the
        origin, no world built."""
        self._gains = GainReporter(self.config.report_gains)
        self._renderer: Any = None
        self._world: World | None = None
        self._scene: NavScene | None = None
        self._arena: Arena = ((0.0, 0.0), (0.0, 0.0))
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_LIMIT)
        self._geo_grid: GeodesicGrid | None = None
        self._geo_field: NDArray[np.float64] | None = None
        self._x = self._y = 0.0
        self._dist = 0.0
        self._pdist = 0.0  # the progress term's distance (straight-line or geodesic)
        if fixed is not None:
            self._set_scene(fixed)

    # -- scene -----------------------------------------------------------------------------------------------
    def _set_scene(self, scene: NavScene) -> None:
        arena = check_scene(scene, self.config, self.sensing_range, self.position_bound)
        self._load(scene.centers, scene.radii, scene.robot_radius, arena, scene.goal, scene.repulsion.d)
        self._scene = scene
        self._draw = None
        if self._renderer is not None:
            self._renderer.set_scene(scene, self._arena)

    def _set_draw(self, draw: SceneDraws) -> None:
        """A random scene: valid by construction, so its :class:`NavScene` is only built when asked for."""
        spec = self.config.random_scenes
        centers = np.stack((draw.cx[0], draw.cy[0]), axis=1)
        g = draw.goal[0].tolist()
        self._load(centers, draw.radius[0], spec.robot_radius, spec.arena, (g[0], g[1]), spec.repulsion.d, True)
        self._scene = None
        self._draw = draw
        if self._renderer is not None:
            self._renderer.set_scene(self.scene, self._arena)

    def _load(
        self,
        centers: NDArray[np.float64],
        radii: NDArray[np.float64],
        rho: float,
        arena: Arena,
        goal: Any,
        d: float,
        drawn: bool = False,
    ) -> None:
        """Load a scene; ``drawn``: a random scene of this reset only (a large one is then indexed and built into
        pymunk only near the robot; a fixed scene once, whole)."""
        self._arena = arena
        self._centers = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
        self._radii = np.asarray(radii, dtype=np.float64).reshape(-1)
        inflated = self._radii + rho
        m = self._radii.size
        self._scan = m <= SCAN_LIMIT
        # candidates (cx, cy, R) in id order (small scenes), else a uniform grid of them
        self._discs = (
            [(cx, cy, ri) for (cx, cy), ri in zip(self._centers.tolist(), inflated.tolist())] if self._scan else []
        )
        self._inflated = inflated
        # large drawn scenes: the obstacles near `_index_box`, indexed on demand; large fixed scenes: all, once
        self._windowed = drawn and not self._scan
        self._index = None if self._scan or drawn else ObstacleIndex(self._centers, inflated, self.sensing_range)
        self._index_box = (math.inf, math.inf, -math.inf, -math.inf)  # where the windowed index serves (none yet)
        self._free_space: FreeSpace | None = None  # where a fixed scene's random starts lie, built on demand
        self._lidar_index: ObstacleIndex | None = None
        self._rho = rho
        # the pymunk world: the whole scene, or (large drawn scenes) the obstacles near the robot, built when a
        # step first needs it
        self._world_at = None
        self._world = None
        self._gx, self._gy = goal
        self._d = d
        self._geodesic_field(arena, self._centers, inflated, goal)

    def _geodesic_field(self, arena: Arena, centers: NDArray[np.float64], inflated: Any, goal: Any) -> None:
        """With ``progress_metric="geodesic"``: the goal distance field of a new scene (the grid kept while the
        arena is)."""
        if self.config.progress_metric == "geodesic":
            grid = self._geo_grid
            if grid is None or grid.arena != arena:
                grid = self._geo_grid = GeodesicGrid(
                    arena, self.config.geodesic_resolution, self.config.geodesic_clearance
                )
            self._geo_field = grid.field(centers, inflated, goal)

    def _sweep_world(self, x: float, y: float) -> World:
        """The pymunk world for a motion from ``(x, y)``: the whole scene, or the obstacles near ``(x, y)``
        (within :data:`WINDOW_STEPS` step lengths, per axis, of where the world was built; a motion of at most
        one step length from a point within half of that of it meets no other)."""
        if self._world is not None and self._world_at is None:
            return self._world
        if not self._windowed:
            self._world = World(self._centers, self._radii, self._rho, 1, self._arena)
            return self._world
        w = self._window
        at = self._world_at
        if self._world is None or at is None or abs(x - at[0]) > 0.5 * w or abs(y - at[1]) > 0.5 * w:
            reach = w + self._radii + self._rho
            near = np.flatnonzero(
                (np.abs(self._centers[:, 0] - x) <= reach) & (np.abs(self._centers[:, 1] - y) <= reach)
            )
            world = self._window_world
            if world is None or world.robot_radius != self._rho or world.arena != self._arena:
                world = self._window_world = World(self._centers[near], self._radii[near], self._rho, 1, self._arena)
            else:  # the windows of every random scene share one world (its arena and robot radius)
                world.set_obstacles(self._centers[near], self._radii[near])
            self._world = world
            self._world_at = (x, y)
            return world
        return self._world

    def _progress_distance(self, x: float, y: float, dist: float) -> float:
        """The distance of the progress term at ``(x, y)``; ``dist`` is the straight-line one."""
        if self._geo_field is None:
            return dist
        assert self._geo_grid is not None
        return self._geo_grid.distance(self._geo_field, x, y, (self._gx, self._gy))

    @property
    def scene(self) -> NavScene | None:
        """The current scene (None before the first reset of an env with random scenes)."""
        if self._scene is None and self._draw is not None:
            self._scene = self._draw.scene(0, self.config.random_scenes)
        return self._scene

    @property
    def arena(self) -> Arena:
        """The walls of the current scene ``((xmin, ymin), (xmax, ymax))``."""
        return self._arena

    @property
    def position(self) -> NDArray[np.float64]:
        """The robot position ``q``, shape ``(2,)`` (a new array)."""
        return np.array([self._x, self._y])

    # -- sensing ---------------------------------------------------------------------------------------------
    def _candidates(self, x: float, y: float) -> list[tuple[float, float, float]]:
        """The obstacles whose surface may lie within the sensing range of ``(x, y)``,
        ``(cx, cy, R)`` in id order: the whole scene when it is small, else the cell of a uniform grid
        (:class:`~rantzer_envs.scenes.spatial.ObstacleIndex`, the batched env's index; about 1 us against
        3-4 us for a pymunk box query)."""
        if self._scan:
            return self._discs
        if not self._windowed:
            assert self._index is not None
            return self._index.near_xy(x, y)
        x0, y0, x1, y1 = self._index_box
        if not (x0 <= x <= x1 and y0 <= y <= y1) or self._index is None:
            # the obstacles whose surface may come within the sensing range of a point within w/2 of (x, y) (per
            # axis; a little more, for the rounding of the box)
            w = self._window_index
            reach = (0.5 + WINDOW_SLACK) * w + self.sensing_range + self._inflated
            near = (np.abs(self._centers[:, 0] - x) <= reach) & (np.abs(self._centers[:, 1] - y) <= reach)
            self._index = ObstacleIndex(self._centers[near], self._inflated[near], self.sensing_range)
            self._index_box = (x - 0.5 * w, y - 0.5 * w, x + 0.5 * w, y + 0.5 * w)
        return self._index.near_xy(x, y)

    def _sense(self, x: float, y: float) -> tuple[ObsType, float, float, bool]:
        """Observation, goal distance, clearance, and whether the disc at ``(x, y)`` overlaps anything: the ``K``
        nearest obstacles in range, the walls in range (or the lidar)."""
        cands = self._candidates(x, y)
        gx = self._gx - x
        gy = self._gy - y
        if self._table_k is not None:
            buf = [gx, gy]
            self._count, clear = sense_local_xy(
                buf, x, y, cands, self._table_k, self.sensing_range, self._d, self._arena, self._rho
            )
            if self._pairs is not None:  # a unicycle senses in its own frame
                rotated, zeros = self._pairs[min(self._count, self._table_k)]  # the rows sensed
                to_robot_frame_trig_xy(buf, rotated, self._cos, self._sin, zeros)
            obs = np.array(buf, dtype=np.float32)
        else:
            _, self._count, clear_o = sense_table_xy(x, y, cands, max(1, len(cands)), self.sensing_range, self._d)
            (x0, y0), (x1, y1) = self._arena
            wall = wall_clearance(x, y, x0, y0, x1, y1, self._rho, SCALAR)
            clear = min(wall, clear_o, self.sensing_range)
            obs = self.layout.encode_xy(gx, gy, lidar=self._lidar(x, y).tolist())
        self._clear = clear
        return obs, math.sqrt(gx * gx + gy * gy), clear, clear <= 0.0

    def _lidar(self, x: float, y: float) -> NDArray[np.float64]:
        """The lidar: the batched env's kernel on this one robot (rays stop at the obstacles' own radii)."""
        q = np.array([[x, y]])
        if self._scan:
            cx, cy, r = self._centers[None, :, 0], self._centers[None, :, 1], self._radii[None, :]
            mask = np.ones(cx.shape, dtype=bool)
        else:
            if self._lidar_index is None:
                self._lidar_index = ObstacleIndex(self._centers, self._radii, self.lidar_range)
            g = self._lidar_index.gather(q)
            cx, cy, r, mask = g.cx, g.cy, g.radius, g.mask
        (x0, y0), (x1, y1) = self._arena
        lo = np.array([[x0, y0]])
        hi = np.array([[x1, y1]])
        return lidar(q, cx, cy, r, mask, lo, hi, np.ones(1, dtype=bool), self._angles, self.lidar_range)[0]

    def _info(self, terms: dict[str, float], success: bool, collision: bool, dist: float, clear: float) -> dict:
        info = {
            "reward_terms": terms,
            "is_success": success,
            "collision": collision,
            "distance": dist,
            "clearance": clear,
            "num_sensed": self._count,
        }
        if self._kin is not None:
            info["heading"] = self._theta
        return info

    # -- gymnasium API ---------------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsType, dict[str, Any]]:
        super().reset(seed=seed)
        options = self._switch_scene(options)
        if self._fixed_scene is None:
            self._draw_scene()
        start = self._start(options.get("start"))
        self._x, self._y = start
        if self._kin is not None:
            self._theta = th = float(self.np_random.uniform(-math.pi, math.pi))
            self._cos, self._sin = math.cos(th), math.sin(th)
            self._command = (0.0, 0.0)
        obs, dist, clear, _ = self._sense(self._x, self._y)
        self._dist = dist
        self._pdist = self._progress_distance(self._x, self._y, dist)
        self._trail.clear()
        self._trail.append(start)
        zero = {"progress": 0.0, "time": 0.0, "goal": 0.0, "collision": 0.0}
        if self.render_mode == "human":
            self.render()
        info = self._info(zero, False, False, dist, clear)
        if self._gains:
            scene = self.scene
            assert scene is not None
            info["gains"] = self._gains.gains(scene, fixed=self._fixed_scene is not None)
        return obs, info

    def _draw_scene(self) -> None:
        """This reset's random scene (and its start), from ``np_random``."""
        self._set_draw(
            draw_scenes([self.np_random], self.config.random_scenes, self._max_active, self._place, search=self._search)
        )

    def _switch_scene(self, options: object) -> dict[str, Any]:
        """The checked ``options`` of a reset, after switching to ``options["scene"]`` if given (None: back to
        random scenes)."""
        options = check_reset_options(options, RESET_OPTIONS)
        if "scene" in options:
            spec = options["scene"]
            new = None if spec is None else nav_scene(spec)
            if new is None:
                check_random_scenes(self.config, self.sensing_range, self.position_bound)
            else:
                self._set_scene(new)
            self._fixed_scene = new
        return options

    def _start(self, requested: object) -> tuple[float, float]:
        """``options["start"]``, else the random scene's or the scene's start, else a random free start (all
        checked)."""
        drawn = self._drawn_start() if requested is None else None
        if drawn is not None:
            return drawn  # drawn clear of every zone and wall by the sampler
        scene = self.scene
        assert scene is not None
        if requested is not None:
            return check_start(requested, scene, self._arena, "options['start']")
        if scene.start is not None:
            return check_start(scene.start, scene, self._arena, "scene.start")
        return check_start(self._free_start(scene), scene, self._arena)

    def _drawn_start(self) -> tuple[float, float] | None:
        """The start drawn with this reset's random scene (None: a fixed scene)."""
        if self._draw is None:
            return None
        s = self._draw.start[0].tolist()
        return (s[0], s[1])

    def _free_start(self, scene: NavScene) -> tuple[float, float]:
        """A uniform start of the fixed ``scene`` outside every repulsion zone, from ``np_random``."""
        if self._free_space is None:
            self._free_space = scene_free_space(scene, self._arena)
        p = draw_free_points([self.np_random], self._free_space, f"scene {scene.name!r}", compiled_free_search())
        return (float(p[0, 0]), float(p[0, 1]))

    def _action_xy(self, action: object) -> tuple[float, float]:
        if type(action) is np.ndarray and action.shape == (2,):
            ax, ay = action.tolist()
        else:
            arr = np.asarray(action, dtype=np.float64)
            if arr.shape != (2,):
                raise ValueError(f"action: must have shape (2,), got shape {arr.shape}")
            ax, ay = arr.tolist()
        if not (math.isfinite(ax) and math.isfinite(ay)):
            raise ValueError(f"action={[ax, ay]}: must be finite (no NaN or inf)")
        # out-of-range actions are clipped to the action space, as Gymnasium envs do
        return ax, ay

    @property
    def heading(self) -> float:
        """The robot's heading ``theta`` (rad; 0 for a holonomic robot)."""
        return self._theta

    def _arc_step(self, ax: float, ay: float) -> tuple[float, float, bool]:
        """A unicycle's (or diff drive's) step: the command held along the exact arc up to a contact."""
        kin = self._kin
        assert kin is not None
        dt = self.config.dt
        v, omega = kin.command_xy(ax, ay, self._command if self._limited else None, dt)
        self._command = (v, omega)
        t, collided = dt, False
        c, s = self._cos, self._sin
        if v != 0.0 and self._clear <= self._free_clearance:  # else the clearance exceeds the arc's length
            (x0, y0), (x1, y1) = self._arena
            rho = self._rho
            box = ((x0 + rho, y0 + rho), (x1 - rho, y1 - rho))
            t = arc_contact_time_xy(
                self._x, self._y, self._theta, v, omega, dt, self._candidates(self._x, self._y), *box, (c, s)
            )
            if t < dt:  # stop the contact skin (arc length) before the contact, as the holonomic step does
                t, collided = max(0.0, t - CONTACT_SKIN / abs(v)), True
        nx, ny, th, c, s = unicycle_motion_trig_xy(self._x, self._y, self._theta, c, s, v, omega, t)
        self._theta = (th + _PI) % _TAU - _PI
        self._cos, self._sin = c, s
        return nx, ny, collided

    def step(self, action: object) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._scene is None and self._draw is None:
            raise RuntimeError("RantzerNav: call reset() before step()")
        if self._kin is not None:
            return self._finish(*self._arc_step(*self._action_xy(action)))
        ax, ay = pipeline.saturate(*self._action_xy(action), SCALAR)
        dx, dy = pipeline.displacement(ax, ay, self._step_len)
        x, y = self._x, self._y
        collided = False
        frac = 1.0
        # the collision backend: pymunk's swept query, unless the clearance sensed at the last
        # position already shows the motion free (no surface within the step length)
        if (dx != 0.0 or dy != 0.0) and self._clear <= self._free_clearance:
            alpha = self._sweep_world(x, y).sweep_static_xy(x, y, dx, dy)
            if alpha < 1.0:
                collided = True
                frac = pipeline.back_off(alpha, dx, dy, SCALAR)
        return self._finish(x + frac * dx, y + frac * dy, collided)

    def _finish(
        self, nx: float, ny: float, collided: bool
    ) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        """Sense at the new position, then the reward terms and the outcome of the step."""
        x, y = self._x, self._y
        obs, dist, clear, inside = self._sense(nx, ny)
        if inside:  # pymunk's query is not exact for grazing or tiny motions: never end inside, stay put
            nx, ny, collided = x, y, True
            obs, dist, clear, _ = self._sense(nx, ny)
        self._x, self._y = nx, ny
        success, terminated = pipeline.outcome(dist, self.config.goal_tolerance, collided)
        pdist = self._progress_distance(nx, ny, dist)
        terms = pipeline.reward_terms(self.config.reward_weights, self._pdist, pdist, success, collided)
        reward = pipeline.total_reward(terms)
        self._dist = dist
        self._pdist = pdist
        if self.render_mode is not None:
            self._trail.append((nx, ny))
            if self.render_mode == "human":
                self.render()
        return obs, reward, terminated, False, self._info(terms, success, collided, dist, clear)

    # -- rendering -------------------------------------------------------------------------------------------
    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn("RantzerNav.render() called without a render_mode; pass render_mode at construction")
            return None
        if self.scene is None:
            raise RuntimeError("RantzerNav: call reset() before render()")
        if self._renderer is None:
            from rantzer_envs.envs.nav.render import NavRenderer

            self._renderer = NavRenderer(self.config, self.sensing_range, self.render_mode, self.metadata["render_fps"])
            self._renderer.set_scene(self.scene, self._arena)
        return self._renderer.draw((self._x, self._y), list(self._trail))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- pickling: the pymunk world and the renderer are rebuilt ---------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_world"] = state["_window_world"] = None
        state["_renderer"] = None
        state["_place"] = state["_search"] = None  # compiled code: found again on unpickling
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._place = compiled_placer()
        self._search = compiled_search()
        self._world_at = None  # rebuilt at the next step that sweeps
