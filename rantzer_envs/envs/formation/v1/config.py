"""The frozen, validated configuration of ``formation_v1``: formation, task, world (scene or random field), sensing.

:meth:`FormationV1Config.from_kwargs` resolves the keyword arguments of ``formation_v1.parallel_env`` (the
keys of :data:`DEFAULT_KWARGS`); every invalid value raises ``ValueError`` naming the field, the value and the
rule. The world of an episode (arena walls and circular obstacles) is the navigation env's scene model: a
fixed ``scene`` (a navigation preset, a scene file or a :class:`~rantzer_envs.scenes.model.NavScene`), or a
random obstacle field drawn per episode by the one episode sampler (:mod:`rantzer_envs.scenes.sampling`),
or (neither) the formation's own arena without obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_formation
from rantzer_envs.core.kinematics import KINEMATICS, Kinematics
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.envs.formation.config import default_dt, formation_kwargs
from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.scenes.formations import SPACING, formation_spec
from rantzer_envs.scenes.model import FormationSpec, NavScene, Obstacle, Point, as_arena, as_point
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.validation import as_int, as_real, coerce_dataclass, is_int

REWARD_MODES = ("agent", "team")
TASKS = ("shape", "goal")
SHAPES = ("fixed", "random")
START_MODES = ("auto", "spec", "random")
OBSERVATION_MODES = ("table", "lidar")
RENDER_MODES = ("human", "rgb_array")
#: Neighbour slots of ``shape="random"`` (the random shapes' Delaunay graphs stay below it).
RANDOM_MAX_DEGREE = 8
#: Default ``max_sensed`` cap (``K = min(N - 1, 8)``).
DEFAULT_MAX_SENSED = 8

#: The keyword arguments of ``formation_v1.parallel_env``, with their defaults.
DEFAULT_KWARGS: dict[str, Any] = {
    "formation": "square",
    "num_robots": None,
    "formation_seed": 0,
    "shape": "fixed",
    "max_degree": None,
    "task": "shape",
    "goal": None,
    "goal_gain": None,
    "scene": None,
    "obstacles": None,
    "start": "auto",
    "max_sensed": None,
    "max_obstacles": 4,
    "goal_flag": False,
    "observation": "table",
    "num_rays": 16,
    "lidar_range": None,
    "reward": "agent",
    "collision_penalty": 1.0,
    "success_bonus": 10.0,
    "terminate_on_collision": False,
    "success_tolerance": 0.02,
    "max_cycles": None,
    "dt": None,
    "v_max": None,
    "kinematics": "holonomic",
    "omega_max": 1.0,
    "forward_only": False,
    "accel_max": None,
    "alpha_max": None,
    "wheel_base": None,
    "render_mode": None,
}


@dataclass(frozen=True)
class ObstacleField:
    """A random obstacle field, drawn at every reset (lengths in the formation's length units).

    Parameters
    ----------
    num_obstacles : int
        Obstacles per episode (``>= 0``).
    half_size : float
        The arena (walls) is ``[-half_size, half_size]^2``.
    radius_range : (float, float)
        Obstacle radii, uniform in this range.
    narrow_gap_prob, narrow_gap_range
        As in navigation: the probability that an obstacle is placed next to an earlier one, and that gap.
    disjoint_zones : bool
        Keep the obstacles' repulsion zones pairwise disjoint.
    min_start_goal : float
        ``task="goal"``: the goal ``q*`` lies at least this far from the start centroid.
    """

    num_obstacles: int = 20
    half_size: float = 6.0
    radius_range: tuple[float, float] = (0.2, 0.5)
    narrow_gap_prob: float = 0.0
    narrow_gap_range: tuple[float, float] = (0.1, 0.3)
    disjoint_zones: bool = False
    min_start_goal: float = 6.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "num_obstacles", as_int(self.num_obstacles, "obstacles.num_obstacles", minimum=0))
        set_(self, "half_size", as_real(self.half_size, "obstacles.half_size", minimum=0.0, strict=True))
        set_(self, "min_start_goal", as_real(self.min_start_goal, "obstacles.min_start_goal", minimum=0.0))
        if self.min_start_goal >= 2.0 * math.sqrt(2.0) * self.half_size:
            raise ValueError(
                f"obstacles.min_start_goal={self.min_start_goal!r}: must be below the arena diagonal "
                f"2 sqrt(2) half_size={2.0 * math.sqrt(2.0) * self.half_size:.6g}"
            )

    @classmethod
    def coerce(cls, value: object) -> ObstacleField | None:
        """None (no field), a count of obstacles, a mapping of some fields, or an :class:`ObstacleField`."""
        if value is None:
            return None
        if is_int(value):
            return cls(num_obstacles=as_int(value, "obstacles", minimum=0))
        if isinstance(value, bool):
            raise ValueError(f"obstacles={value!r}: must be None, an obstacle count or a mapping of ObstacleField")
        return coerce_dataclass(cls, value, "obstacles")

    def scenes(self, spec: FormationSpec) -> RandomScenes:
        """The navigation sampler's scene spec (:class:`~rantzer_envs.envs.nav.config.RandomScenes`) for the
        robots of ``spec``: their radius and repulsion profile."""
        return RandomScenes(
            num_obstacles=self.num_obstacles,
            half_size=self.half_size,
            radius_range=self.radius_range,
            narrow_gap_prob=self.narrow_gap_prob,
            narrow_gap_range=self.narrow_gap_range,
            disjoint_zones=self.disjoint_zones,
            min_start_goal=0.0,
            robot_radius=spec.robot_radius,
            repulsion=spec.repulsion,
        )


def _scene(value: object) -> NavScene | None:
    """A fixed scene: a navigation preset name, a scene file, a NavScene, or a mapping ``{obstacles, arena}``."""
    if value is None:
        return None
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"obstacles", "arena"})
        if unknown or "arena" not in value:
            raise ValueError(
                f"scene={value!r}: a mapping needs 'arena' and may hold 'obstacles' (a list of "
                "{center: [x, y], radius: r}); unknown keys " + str(unknown)
            )
        obs = []
        for k, o in enumerate(value.get("obstacles", ())):
            if not isinstance(o, dict) or set(o) != {"center", "radius"}:
                raise ValueError(f"scene.obstacles[{k}]={o!r}: must be {{center: [x, y], radius: r}}")
            obs.append(Obstacle(center=as_point(o["center"], f"scene.obstacles[{k}].center"), radius=o["radius"]))
        arena = as_arena(value["arena"], "scene.arena")
        assert arena is not None
        return _scene_without_goal(obs, arena)
    if not isinstance(value, (str, Path, NavScene)):
        raise ValueError(f"scene={value!r}: must be None, a navigation preset, a scene file, a NavScene or a mapping")
    return nav_scene(value)


def _scene_without_goal(obs: list[Any], arena: tuple[Point, Point]) -> NavScene:
    """A NavScene of ``obs`` and ``arena``. Its goal and repulsion are unused (the env has its own goals and the
    formation's profile): the goal is a grid point of the arena outside every obstacle, the profile negligible."""
    (x0, y0), (x1, y1) = arena
    d = (1e-6 * max(x1 - x0, y1 - y0)) ** 2
    tiny = RepulsiveProfile(k_r=d * d, c=d / 3, d=d)
    centers = np.array([o.center for o in obs], dtype=np.float64).reshape(-1, 2)
    radii = np.array([o.radius for o in obs], dtype=np.float64)
    u = np.linspace(0.0, 1.0, 41)
    px, py = np.meshgrid(x0 + u * (x1 - x0), y0 + u * (y1 - y0))
    pts = np.stack([px.ravel(), py.ravel()], axis=1)
    diff = pts[:, None, :] - centers[None, :, :]
    free = np.all(np.einsum("pmi,pmi->pm", diff, diff) - radii**2 > 2 * d, axis=1)
    goal = (float(pts[np.argmax(free), 0]), float(pts[np.argmax(free), 1])) if free.any() else arena[0]
    try:
        return NavScene(goal=goal, repulsion=tiny, obstacles=tuple(obs), arena=arena, name="custom")
    except ValueError as err:
        raise ValueError(f"scene: {err}") from None


def _count(value: object, name: str, minimum: int) -> int:
    if not is_int(value):
        raise ValueError(f"{name}={value!r}: must be an integer >= {minimum}")
    return as_int(value, name, minimum=minimum)


def _flag(value: object, name: str) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name}={value!r}: must be True or False")
    return value


@dataclass(frozen=True)
class FormationV1Config:
    """Everything ``formation_v1`` needs, validated; build it with :meth:`from_kwargs` (the Arguments of
    :class:`~rantzer_envs.envs.formation.v1.parallel.FormationV1Env` describe each field).

    ``spec`` is the formation of the robots (radius, repulsion, sensing range; the shape when
    ``shape="fixed"``); ``scene`` a fixed world, ``random_field`` a random one (at most one of them);
    ``arena`` the walls (the scene's, the field's, or else the formation's). ``length_scale`` ``L`` is the
    median ``|c_ij|`` of ``spec``: observations are lengths divided by it.
    """

    spec: FormationSpec
    shape: str
    max_degree: int
    task: str
    goal: Point | None
    goal_gain: float
    scene: NavScene | None
    random_field: ObstacleField | None
    start: str
    max_sensed: int
    max_obstacles: int
    goal_flag: bool
    observation: str
    num_rays: int
    lidar_range: float
    reward: str
    collision_penalty: float
    success_bonus: float
    terminate_on_collision: bool
    success_tolerance: float
    max_cycles: int
    dt: float
    v_max: float
    kinematics: str
    omega_max: float
    forward_only: bool
    accel_max: float | None
    alpha_max: float | None
    wheel_base: float
    render_mode: str | None
    length_scale: float = field(init=False)
    arena: tuple[Point, Point] = field(init=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        spec = self.spec
        for name, value, allowed in (
            ("shape", self.shape, SHAPES),
            ("task", self.task, TASKS),
            ("start", self.start, START_MODES),
            ("observation", self.observation, OBSERVATION_MODES),
            ("reward", self.reward, REWARD_MODES),
        ):
            if value not in allowed:
                raise ValueError(f"{name}={value!r}: must be one of {allowed}")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={self.render_mode!r}: must be None or one of {RENDER_MODES}")
        if self.scene is not None and self.random_field is not None:
            raise ValueError("scene, obstacles: give a fixed scene or a random obstacle field, not both")
        set_(self, "terminate_on_collision", _flag(self.terminate_on_collision, "terminate_on_collision"))
        set_(self, "goal_flag", _flag(self.goal_flag, "goal_flag"))
        set_(self, "max_cycles", _count(self.max_cycles, "max_cycles", 1))
        for name in ("dt", "v_max", "success_tolerance", "lidar_range"):
            set_(self, name, as_real(getattr(self, name), name, minimum=0.0, strict=True))
        for name in ("collision_penalty", "success_bonus", "goal_gain"):
            set_(self, name, as_real(getattr(self, name), name, minimum=0.0))
        set_(self, "max_sensed", _count(self.max_sensed, "max_sensed", 1))
        set_(self, "max_obstacles", _count(self.max_obstacles, "max_obstacles", 1))
        set_(self, "num_rays", _count(self.num_rays, "num_rays", 1))
        set_(self, "max_degree", _count(self.max_degree, "max_degree", 1))
        if self.shape == "fixed" and self.max_degree < int(spec.table.index.shape[1]):
            raise ValueError(
                f"max_degree={self.max_degree}: the formation {spec.name!r} has a robot of degree "
                f"{int(spec.table.index.shape[1])}; max_degree must be at least that"
            )
        set_(self, "length_scale", float(np.median(np.linalg.norm(spec.offset_array, axis=1))))
        if self.scene is not None:
            arena = self.scene.arena
            if arena is None:
                raise ValueError(f"scene={self.scene.name!r}: has no arena; formation_v1 needs walls")
        elif self.random_field is not None:
            h = self.random_field.half_size
            arena = ((-h, -h), (h, h))
            self.random_field.scenes(spec)  # validates the field against the robots (obstacle size vs arena)
        elif self.task == "goal":
            h = ObstacleField().half_size * self.length_scale
            arena = ((-h, -h), (h, h))
        elif self.shape == "random":
            arena = random_shape_arena(spec.num_robots)
        else:
            if spec.arena is None:
                raise ValueError(
                    f"formation={spec.name!r}: has no arena; give scene=... or obstacles=... for the walls"
                )
            arena = spec.arena
        set_(self, "arena", arena)
        if self.goal is not None:
            if self.task != "goal":
                raise ValueError(f"goal={self.goal!r}: only task='goal' has a goal")
            set_(self, "goal", as_point(self.goal, "goal"))
        if self.start == "spec" and (spec.start is None or self.shape == "random" or self.task == "goal"):
            raise ValueError("start='spec': needs a formation with start positions, shape='fixed' and task='shape'")
        if self.kinematics not in KINEMATICS:
            raise ValueError(f"kinematics={self.kinematics!r}: must be one of {KINEMATICS}")
        kin = self.robot_kinematics_of(self.kinematics)  # validates omega_max, wheel_base, the limits
        for name in ("omega_max", "wheel_base", "accel_max", "alpha_max"):
            set_(self, name, getattr(kin, name))
        set_(self, "forward_only", kin.forward_only)
        if self.kinematics != "holonomic" and self.observation != "table":
            raise ValueError(
                f"kinematics={self.kinematics!r}: needs observation='table' (got observation={self.observation!r}; "
                "the lidar's rays are in the world frame)"
            )
        if spec.sensing_range < math.sqrt(spec.repulsion.d) * (1 - 1e-12):
            raise ValueError(
                f"sensing_range={spec.sensing_range!r}: must be >= sqrt(d)={math.sqrt(spec.repulsion.d):.6g} so that "
                "every obstacle with active repulsion is sensed (docs/theory.md, 'The repulsive profile')"
            )

    def robot_kinematics_of(self, kind: str) -> Kinematics:
        """The :class:`~rantzer_envs.core.kinematics.Kinematics` of this config's limits for ``kind``."""
        return Kinematics.of_limits(kind, self)

    @property
    def robot_kinematics(self) -> Kinematics | None:
        """The robots' kinematics model, None for the holonomic robot."""
        return None if self.kinematics == "holonomic" else self.robot_kinematics_of(self.kinematics)

    @property
    def num_robots(self) -> int:
        return self.spec.num_robots

    @property
    def step_length(self) -> float:
        """``v_max dt``: the displacement of a unit action."""
        return self.v_max * self.dt

    @property
    def zone_radius(self) -> float:
        """Centre distance where robot-robot repulsion switches off, ``sqrt(d + 4 r_a^2)``."""
        return float(self.spec.repulsion.zone_radius(2 * self.spec.robot_radius))

    @property
    def num_obstacles(self) -> int:
        """``M`` (fixed per env: the scene's or the field's)."""
        if self.scene is not None:
            return len(self.scene.obstacles)
        return 0 if self.random_field is None else self.random_field.num_obstacles

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> FormationV1Config:
        """Resolve ``formation_v1.parallel_env`` keyword arguments (see :data:`DEFAULT_KWARGS`).

        Unknown keys raise ``ValueError``. Derived defaults: ``v_max = L`` per time unit; ``dt`` as
        ``formation_v0``; ``max_cycles`` twice the steps to cross the arena diagonal at full speed (at least
        500); ``max_sensed = min(N - 1, 8)``; ``max_degree`` the formation's (8 for ``shape="random"``);
        ``lidar_range = 2 L``; ``goal_gain`` the formation gain (bound (11) times 1.1); ``wheel_base`` the
        robot's diameter ``2 r_a``.
        """
        args = formation_kwargs(kwargs, DEFAULT_KWARGS)
        formation = args["formation"]
        seed = args["formation_seed"]
        if seed is not None and (not is_int(seed) or seed < 0):
            raise ValueError(f"formation_seed={seed!r}: must be None or an integer >= 0")
        n = args["num_robots"]
        if n is not None and (not is_int(n) or n < 2):
            raise ValueError(f"num_robots={n!r}: must be an integer >= 2 (a formation needs two robots)")
        if args["shape"] == "random" and isinstance(formation, str) and formation == "square" and n is not None:
            formation = "random"  # the default formation names the scale only; a random shape takes any N
        spec = formation_spec(formation, n, None if seed is None else int(seed))
        scale = float(np.median(np.linalg.norm(spec.offset_array, axis=1)))
        v_max = scale if args["v_max"] is None else args["v_max"]
        v = as_real(v_max, "v_max", minimum=0.0, strict=True)
        dt = default_dt(spec, v) if args["dt"] is None else args["dt"]
        k = args["max_sensed"]
        if k is None:
            k = min(spec.num_robots - 1, DEFAULT_MAX_SENSED)
        degree = args["max_degree"]
        if degree is None:
            degree = RANDOM_MAX_DEGREE if args["shape"] == "random" else int(spec.table.index.shape[1])
        lidar_range = 2.0 * scale if args["lidar_range"] is None else args["lidar_range"]
        goal_gain = args["goal_gain"]
        if goal_gain is None:
            goal_gain = PAPER_GAIN_FACTOR * gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
        cfg = cls(
            spec=spec,
            shape=args["shape"],
            max_degree=degree,
            task=args["task"],
            goal=args["goal"],
            goal_gain=goal_gain,
            scene=_scene(args["scene"]),
            random_field=ObstacleField.coerce(args["obstacles"]),
            start=args["start"],
            max_sensed=k,
            max_obstacles=args["max_obstacles"],
            goal_flag=args["goal_flag"],
            observation=args["observation"],
            num_rays=args["num_rays"],
            lidar_range=lidar_range,
            reward=args["reward"],
            collision_penalty=args["collision_penalty"],
            success_bonus=args["success_bonus"],
            terminate_on_collision=args["terminate_on_collision"],
            success_tolerance=args["success_tolerance"],
            max_cycles=1 if args["max_cycles"] is None else args["max_cycles"],
            dt=dt,
            v_max=v_max,
            kinematics=args["kinematics"],
            omega_max=args["omega_max"],
            forward_only=args["forward_only"],
            accel_max=args["accel_max"],
            alpha_max=args["alpha_max"],
            wheel_base=2.0 * spec.robot_radius if args["wheel_base"] is None else args["wheel_base"],
            render_mode=args["render_mode"],
        )
        if args["max_cycles"] is None:
            (x0, y0), (x1, y1) = cfg.arena
            diagonal = math.hypot(x1 - x0, y1 - y0)
            cycles = max(500, math.ceil(2.0 * diagonal / cfg.step_length / 100.0) * 100)
            object.__setattr__(cfg, "max_cycles", cycles)
        return cfg


def random_shape_arena(num_robots: int) -> tuple[Point, Point]:
    """The walls of ``shape="random"`` without obstacles: the bounding box of the lattice of ``ceil(sqrt N)``
    columns and ``ceil(N / columns)`` rows jittered by ``0.2 L`` (where
    :func:`~rantzer_envs.scenes.formations.random_formation` draws its sites) grown by ``L / 2`` on each side,
    centred on the origin: every random shape of ``N`` robots fits in it."""
    cols = math.ceil(math.sqrt(num_robots))
    rows = math.ceil(num_robots / cols)
    hx = SPACING * ((cols - 1) + 0.4) / 2 + SPACING / 2
    hy = SPACING * ((rows - 1) + 0.4) / 2 + SPACING / 2
    return ((-hx, -hy), (hx, hy))
