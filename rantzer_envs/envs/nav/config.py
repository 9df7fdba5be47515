"""The validated, frozen configuration of RantzerNav (dynamics, sensing, reward weights, random scenes)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from rantzer_envs.core.kinematics import KINEMATICS, Kinematics
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.envs.nav.gains import GAIN_NAMES
from rantzer_envs.scenes.presets import FIG1_REPULSION
from rantzer_envs.validation import as_int, as_real, coerce_dataclass, is_int

OBSERVATION_MODES = ("table", "lidar")
#: Env versions: 0 is the frozen ``RantzerNav-v0``, 1 is ``RantzerNav-v1`` (local sensing, walls observed).
VERSIONS = (0, 1)
PROGRESS_METRICS = ("euclidean", "geodesic")


def _positive_int(value: object, name: str, minimum: int = 1) -> int:
    if not is_int(value):
        raise ValueError(f"{name}={value!r}: must be an integer >= {minimum}")
    return as_int(value, name, minimum=minimum)


def _flag(value: object, name: str) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name}={value!r}: must be True or False")
    return value


def _gain_names(value: object) -> tuple[str, ...]:
    names = (value,) if isinstance(value, str) else value
    if isinstance(names, (tuple, list)) and "safe" in names:
        raise ValueError(
            f"report_gains={value!r}: the env reports only {GAIN_NAMES}; the auditor's 'safe' gain is chosen on the "
            "policy side (rantzer_envs.policies.gains.scene_gain(env.scene_at(i), 'safe'), AnalyticNavPolicy.bind_rows)"
        )
    if not isinstance(names, (tuple, list)) or any(n not in GAIN_NAMES for n in names) or len(set(names)) < len(names):
        raise ValueError(f"report_gains={value!r}: must be a tuple of distinct names from {GAIN_NAMES}")
    return tuple(names)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named reward terms (all ``>= 0``).

    ``reward = progress * (d_prev - d) - time + goal * [success] - collision * [collision]``, with ``d`` the
    distance to the goal (length units).
    """

    progress: float = 1.0
    time: float = 0.01
    goal: float = 10.0
    collision: float = 10.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = as_real(getattr(self, f.name), f"reward_weights.{f.name}", minimum=0.0)
            object.__setattr__(self, f.name, value)

    @classmethod
    def coerce(cls, value: object) -> RewardWeights:
        """A :class:`RewardWeights`, or a mapping of some of its fields."""
        return coerce_dataclass(cls, value, "reward_weights")


@dataclass(frozen=True)
class RandomScenes:
    """Parameters of the random scenes drawn at each reset when the env has no fixed scene.

    Parameters
    ----------
    num_obstacles : int
        Obstacles per scene (``>= 0``).
    half_size : float
        The arena is ``[-half_size, half_size]^2`` (length units).
    radius_range : (float, float)
        Obstacle radii are uniform in this range.
    narrow_gap_prob : float
        Probability that an obstacle is placed next to an earlier one with a narrow surface gap.
    narrow_gap_range : (float, float)
        Surface gaps of those pairs (the gaps that trap the analytic controller, see docs/theory.md,
        "The gap trap").
    disjoint_zones : bool
        Keep the repulsion zones pairwise disjoint (no spurious minima for any gain, see docs/theory.md,
        "What is true").
    min_start_goal : float
        Minimum start-goal distance.
    robot_radius : float
        Disc robot radius (0: point robot).
    repulsion : RepulsiveProfile
        ``k_r, c, d`` of every random scene (Figure 1's by default).
    """

    num_obstacles: int = 8
    half_size: float = 5.0
    radius_range: tuple[float, float] = (0.3, 0.8)
    narrow_gap_prob: float = 0.25
    narrow_gap_range: tuple[float, float] = (0.02, 0.15)
    disjoint_zones: bool = False
    min_start_goal: float = 4.0
    robot_radius: float = 0.0
    repulsion: RepulsiveProfile = FIG1_REPULSION

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "num_obstacles", _positive_int(self.num_obstacles, "num_obstacles", minimum=0))
        set_(self, "half_size", as_real(self.half_size, "half_size", minimum=0.0, strict=True))
        for name in ("radius_range", "narrow_gap_range"):
            value = getattr(self, name)
            if not isinstance(value, (tuple, list)) or len(value) != 2:
                raise ValueError(f"{name}={value!r}: must be a pair (low, high)")
            lo = as_real(value[0], f"{name}[0]", minimum=0.0, strict=True)
            hi = as_real(value[1], f"{name}[1]", minimum=0.0, strict=True)
            if hi < lo:
                raise ValueError(f"{name}={value!r}: low must be <= high")
            set_(self, name, (lo, hi))
        p = as_real(self.narrow_gap_prob, "narrow_gap_prob", minimum=0.0)
        if p > 1.0:
            raise ValueError(f"narrow_gap_prob={p!r}: must be in [0, 1]")
        set_(self, "narrow_gap_prob", p)
        set_(self, "disjoint_zones", _flag(self.disjoint_zones, "disjoint_zones"))
        set_(self, "min_start_goal", as_real(self.min_start_goal, "min_start_goal", minimum=0.0))
        set_(self, "robot_radius", as_real(self.robot_radius, "robot_radius", minimum=0.0))
        if not isinstance(self.repulsion, RepulsiveProfile):
            raise ValueError(f"repulsion={self.repulsion!r}: must be a RepulsiveProfile")
        if 2 * (self.radius_range[1] + self.robot_radius) + 0.5 >= 2 * self.half_size:
            raise ValueError(
                f"radius_range={self.radius_range}: obstacles of that size do not fit in the arena "
                f"of half_size={self.half_size}"
            )

    @property
    def arena(self) -> tuple[tuple[float, float], tuple[float, float]]:
        h = self.half_size
        return ((-h, -h), (h, h))

    @property
    def max_zone_radius(self) -> float:
        """The largest centre distance ``sqrt(d + R^2)`` at which any random obstacle still repels."""
        return math.sqrt(self.repulsion.d + (self.radius_range[1] + self.robot_radius) ** 2)

    @classmethod
    def coerce(cls, value: object) -> RandomScenes:
        """A :class:`RandomScenes`, or a mapping of some of its fields."""
        return coerce_dataclass(cls, value, "random_scenes")


@dataclass(frozen=True)
class NavConfig:
    """Everything of RantzerNav except the scene and the render mode; invalid values raise ``ValueError``.

    Parameters
    ----------
    version : {0, 1}
        ``1`` (``RantzerNav-v1``): the table holds the ``K`` nearest obstacles whose surface lies within the
        sensing range (any number of obstacles per scene) and the arena walls within range. ``0``
        (``RantzerNav-v0``, frozen): every obstacle whose centre is within range, at most ``K`` per scene, no
        walls. The registered ids set it; a directly built env is version ``1``: ask for ``0`` explicitly.
    dt : float
        Zero-order-hold step (time units), ``> 0``.
    v_max : float
        Speed limit (length / time), ``> 0``; the action is scaled by it.
    goal_tolerance : float
        Success when the distance to the goal is ``<= goal_tolerance`` (length units), ``> 0``.
    max_obstacles : int
        ``K >= 1``, rows of the obstacle table. Version 0 rejects a scene with more than ``K`` obstacles;
        version 1 keeps the ``K`` nearest in range (and raises if an active repulsion zone would be dropped).
    sensing_range : float or None
        Obstacles whose centre is within this distance are observed. None: the smallest range covering every
        active repulsion zone, ``max_o sqrt(d + R_o^2)``, plus ``sensing_margin``. A given value must be at
        least ``max_o sqrt(d + R_o^2)`` (see docs/theory.md, "The repulsive profile").
    sensing_margin : float
        Added to the automatic sensing range, ``>= 0``.
    observation_mode : {"table", "lidar"}
        The obstacle table, or ``num_rays`` ray-cast ranges.
    num_rays : int
        Lidar rays (``observation_mode="lidar"``), evenly spaced from angle 0.
    lidar_range : float or None
        Maximum lidar range; None: the sensing range.
    reward_weights : RewardWeights or mapping
        Weights of the named reward terms.
    progress_metric : {"euclidean", "geodesic"}
        The goal distance ``d`` of the ``progress`` reward term: straight-line, or the length of the shortest
        path around the obstacles on a grid of spacing ``geodesic_resolution``
        (:mod:`rantzer_envs.envs.nav.geodesic`; a shaping term that points around obstacles, as PointNav
        rewards do). Success and ``info["distance"]`` always use the straight-line distance. The grid is
        solved once per new scene, about 3-4 ms at the default spacing on a 10 x 10 arena.
    geodesic_resolution : float
        Grid spacing of the geodesic distance (length units), ``> 0``.
    geodesic_clearance : float
        The distance the geodesic path keeps from every surface (length units), ``>= 0``: surface gaps
        narrower than about twice this are closed, so the progress term points around narrow pairs instead
        of into them.
    random_scenes : RandomScenes or mapping
        Random-scene parameters (only with ``scene=None``).
    arena_margin : float
        A scene without an arena gets walls at the bounding box of its goal, start and obstacles, grown
        by this margin.
    heatmap_k_a : float or None
        Gain of the potential heat map drawn by the renderer (None: no heat map).
    render_size : int
        Side of the rendered square image in pixels.
    report_gains : tuple of {"paper"}
        Gains reported in ``info["gains"]`` at each reset (:mod:`rantzer_envs.envs.nav.gains`): ``"paper"``
        is ``1.1 M m1`` of the scene (bound (6)). Empty (default): none, as it costs time at every new scene
        (about 5 ms for a random scene). The auditor's safe gain is not the env's: policies bind it from the
        scene (:mod:`rantzer_envs.policies.gains`).
    kinematics : {"holonomic", "unicycle", "diff_drive"}
        ``"holonomic"`` (default, the paper's ``q' = u``): the action is a velocity in units of ``v_max``.
        ``"unicycle"``: the action is ``(v, omega)`` in units of ``(v_max, omega_max)``; ``"diff_drive"``: the
        wheel speeds ``(v_l, v_r)`` in units of ``v_max`` with ``wheel_base``. Both move along the exact arc
        and observe the goal, the obstacles and the walls in the robot's frame (version 1, table mode; see
        docs/theory.md, "Robots that cannot move sideways").
    omega_max : float
        Turn-rate limit (rad / time) of the unicycle, ``> 0``.
    forward_only : bool
        Restrict the forward speed to ``v >= 0``.
    accel_max, alpha_max : float or None
        Limits of ``|dv/dt|`` and ``|d omega/dt|`` (``> 0``; None: none).
    wheel_base : float
        Distance between the wheels of ``"diff_drive"`` (length units), ``> 0``.
    """

    version: int = 1
    dt: float = 0.1
    v_max: float = 1.0
    goal_tolerance: float = 0.1
    max_obstacles: int = 8
    sensing_range: float | None = None
    sensing_margin: float = 0.1
    observation_mode: str = "table"
    num_rays: int = 32
    lidar_range: float | None = None
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    progress_metric: str = "euclidean"
    geodesic_resolution: float = 0.1
    geodesic_clearance: float = 0.0
    random_scenes: RandomScenes = field(default_factory=RandomScenes)
    arena_margin: float = 1.0
    heatmap_k_a: float | None = None
    render_size: int = 512
    report_gains: tuple[str, ...] = ()
    kinematics: str = "holonomic"
    omega_max: float = 1.0
    forward_only: bool = False
    accel_max: float | None = None
    alpha_max: float | None = None
    wheel_base: float = 0.5

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not is_int(self.version) or self.version not in VERSIONS:
            raise ValueError(f"version={self.version!r}: must be one of {VERSIONS}")
        set_(self, "dt", as_real(self.dt, "dt", minimum=0.0, strict=True))
        set_(self, "v_max", as_real(self.v_max, "v_max", minimum=0.0, strict=True))
        set_(self, "goal_tolerance", as_real(self.goal_tolerance, "goal_tolerance", minimum=0.0, strict=True))
        set_(self, "max_obstacles", _positive_int(self.max_obstacles, "max_obstacles"))
        if self.sensing_range is not None:
            set_(self, "sensing_range", as_real(self.sensing_range, "sensing_range", minimum=0.0, strict=True))
        set_(self, "sensing_margin", as_real(self.sensing_margin, "sensing_margin", minimum=0.0))
        if self.observation_mode not in OBSERVATION_MODES:
            raise ValueError(f"observation_mode={self.observation_mode!r}: must be one of {OBSERVATION_MODES}")
        set_(self, "num_rays", _positive_int(self.num_rays, "num_rays"))
        if self.lidar_range is not None:
            set_(self, "lidar_range", as_real(self.lidar_range, "lidar_range", minimum=0.0, strict=True))
        set_(self, "reward_weights", RewardWeights.coerce(self.reward_weights))
        if self.progress_metric not in PROGRESS_METRICS:
            raise ValueError(f"progress_metric={self.progress_metric!r}: must be one of {PROGRESS_METRICS}")
        h = as_real(self.geodesic_resolution, "geodesic_resolution", minimum=0.0, strict=True)
        set_(self, "geodesic_resolution", h)
        set_(self, "geodesic_clearance", as_real(self.geodesic_clearance, "geodesic_clearance", minimum=0.0))
        set_(self, "random_scenes", RandomScenes.coerce(self.random_scenes))
        set_(self, "arena_margin", as_real(self.arena_margin, "arena_margin", minimum=0.0, strict=True))
        if self.heatmap_k_a is not None:
            set_(self, "heatmap_k_a", as_real(self.heatmap_k_a, "heatmap_k_a", minimum=0.0, strict=True))
        set_(self, "render_size", _positive_int(self.render_size, "render_size", minimum=64))
        set_(self, "report_gains", _gain_names(self.report_gains))
        if self.kinematics not in KINEMATICS:
            raise ValueError(f"kinematics={self.kinematics!r}: must be one of {KINEMATICS}")
        kin = self.robot_kinematics_of(self.kinematics)  # validates omega_max, wheel_base, the limits
        for name in ("omega_max", "wheel_base", "accel_max", "alpha_max"):
            set_(self, name, getattr(kin, name))
        set_(self, "forward_only", kin.forward_only)
        if self.kinematics != "holonomic" and (self.version < 1 or self.observation_mode != "table"):
            raise ValueError(
                f"kinematics={self.kinematics!r}: needs version=1 and observation_mode='table' "
                f"(got version={self.version}, observation_mode={self.observation_mode!r})"
            )

    def robot_kinematics_of(self, kind: str) -> Kinematics:
        """The :class:`~rantzer_envs.core.kinematics.Kinematics` of this config's limits for ``kind``."""
        return Kinematics.of_limits(kind, self)

    @property
    def robot_kinematics(self) -> Kinematics | None:
        """The robot's kinematics model, None for the holonomic robot."""
        return None if self.kinematics == "holonomic" else self.robot_kinematics_of(self.kinematics)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> NavConfig:
        """A config from keyword arguments; unknown keys raise ``ValueError`` listing the allowed ones."""
        allowed = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - allowed)
        if unknown:
            raise ValueError(f"unknown argument(s) {unknown}; allowed are {sorted(allowed)} plus scene, render_mode")
        return cls(**kwargs)
