"""The frozen, validated configuration of the formation env: resolved spec, rewards, time step, limits."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.scenes.formations import formation_spec
from rantzer_envs.scenes.model import FormationSpec
from rantzer_envs.validation import as_int, is_int, is_real

REWARD_MODES = ("agent", "team")
START_MODES = ("auto", "spec", "random")
RENDER_MODES = ("human", "rgb_array")

#: The keyword arguments of ``formation_v0.parallel_env`` (stable), with their defaults.
DEFAULT_KWARGS: dict[str, Any] = {
    "formation": "paper-fig2",
    "num_robots": None,
    "formation_seed": 0,
    "reward": "agent",
    "max_cycles": None,
    "dt": None,
    "v_max": None,
    "success_tolerance": 0.02,
    "collision_penalty": 10.0,
    "success_bonus": 10.0,
    "max_sensed": None,
    "start": "auto",
    "render_mode": None,
}


def max_sensed_bound(sensing_range: float, robot_radius: float, num_robots: int) -> int:
    """Most robots that can lie within ``sensing_range`` of a robot without overlapping (area bound).

    Discs of radius ``r_a`` with centres within ``s`` of robot ``i`` lie, with ``i``'s own disc, inside
    the disc of radius ``s + r_a`` and are disjoint: at most ``floor(((s + r_a) / r_a)^2) - 1`` others.
    Capped at ``num_robots - 1``.
    """
    area_bound = int(np.floor(((sensing_range + robot_radius) / robot_radius) ** 2)) - 1
    return max(1, min(num_robots - 1, area_bound))


def default_dt(spec: FormationSpec, v_max: float) -> float:
    """The default time step: a full-speed step ``v_max dt`` stays below half the contact gap ``g*``.

    Near contact ``beta ~ 4 r_a g`` and the repulsive speed is ``k_r / (4 r_a g^2)``; it balances an
    attraction of ``F = 4 v_max`` at ``g* = sqrt(k_r / (4 r_a F))``. The controller (8) then settles
    without touching when ``v_max dt <= g* / 2``. Also ``v_max dt <= (sqrt(d + 4 r_a^2) - 2 r_a) / 5``
    (a step crosses at most a fifth of the repulsion zone) and ``dt <= 0.05``.
    """
    r_a = spec.robot_radius
    gap = float(np.sqrt(spec.repulsion.k_r / (4.0 * r_a * 4.0 * v_max)))
    zone = float(spec.repulsion.zone_radius(2 * r_a)) - 2 * r_a
    return float(min(0.05, 0.5 * gap / v_max, 0.2 * zone / v_max))


def default_max_cycles(spec: FormationSpec, step_length: float) -> int:
    """Twice the steps to cross the bounding box of arena, start and desired shape at full speed, at least 500.

    Enough for the controller (8) with the paper gain to form every preset from its starts (the slowest is
    ``line``, whose path graph has the smallest algebraic connectivity).
    """
    parts = [spec.desired]
    for extra in (spec.start, spec.arena):
        if extra is not None:
            parts.append(np.array(extra, dtype=np.float64).reshape(-1, 2))
    pts = np.concatenate(parts)
    diagonal = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    return max(500, int(np.ceil(2.0 * diagonal / step_length / 100.0)) * 100)


def _positive(value: object, name: str) -> float:
    if not is_real(value):
        raise ValueError(f"{name}={value!r}: must be a real number > 0")
    out = float(value)  # type: ignore[arg-type]
    if not np.isfinite(out) or out <= 0:
        raise ValueError(f"{name}={value!r}: must be a finite number > 0")
    return out


def _non_negative(value: object, name: str) -> float:
    if not is_real(value):
        raise ValueError(f"{name}={value!r}: must be a real number >= 0")
    out = float(value)  # type: ignore[arg-type]
    if not np.isfinite(out) or out < 0:
        raise ValueError(f"{name}={value!r}: must be a finite number >= 0")
    return out


def _count(value: object, name: str, minimum: int) -> int:
    if not is_int(value):
        raise ValueError(f"{name}={value!r}: must be an integer >= {minimum}")
    return as_int(value, name, minimum=minimum)


def formation_kwargs(kwargs: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """``defaults`` updated by ``kwargs`` (a formation env's keyword arguments): unknown keys and a ``formation``
    that is not a preset name, a file path or a :class:`FormationSpec` raise ``ValueError``."""
    unknown = sorted(set(kwargs) - set(defaults))
    if unknown:
        raise ValueError(f"unknown keyword argument(s) {unknown}; allowed are {sorted(defaults)}")
    args = {**defaults, **kwargs}
    formation = args["formation"]
    if not isinstance(formation, (str, Path, FormationSpec)):
        raise ValueError(f"formation={formation!r}: must be a preset name, a file path or a FormationSpec")
    return args


@dataclass(frozen=True)
class FormationConfig:
    """Everything the formation env needs, validated; build it with :meth:`from_kwargs`.

    Attributes
    ----------
    spec : FormationSpec
        The formation task (graph, offsets, robot radius, sensing range, repulsion, start, arena).
    reward : {"agent", "team"}
        Per-agent reward (decrease of ``gamma_i``, own collisions) or one team reward (decrease of ``a(q)``).
    max_cycles : int
        Truncation after this many steps.
    dt : float
        Time step (time units); a step moves robot ``i`` by ``dt * v_i``.
    v_max : float
        Speed of a unit action (length / time).
    success_tolerance : float
        Success when every edge error ``|q_i - q_j - c_ij|`` is below ``success_tolerance * length_scale``.
    collision_penalty, success_bonus : float
        Weights of the ``collision`` and ``success`` reward terms.
    max_sensed : int
        ``K``, the number of sensed-robot slots per observation.
    start : {"auto", "spec", "random"}
        Initial positions: the spec's (``"auto"`` falls back to random when the spec has none) or random.
    render_mode : {"human", "rgb_array"} or None
    length_scale : float
        Median ``|c_ij|``; observations are lengths divided by it.
    """

    spec: FormationSpec
    reward: str
    max_cycles: int
    dt: float
    v_max: float
    success_tolerance: float
    collision_penalty: float
    success_bonus: float
    max_sensed: int
    start: str
    render_mode: str | None
    length_scale: float = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.spec, FormationSpec):
            raise ValueError(f"formation={self.spec!r}: must resolve to a FormationSpec")
        if self.reward not in REWARD_MODES:
            raise ValueError(f"reward={self.reward!r}: must be one of {REWARD_MODES}")
        if self.start not in START_MODES:
            raise ValueError(f"start={self.start!r}: must be one of {START_MODES}")
        if self.start == "spec" and self.spec.start is None:
            raise ValueError(f"start='spec': the formation {self.spec.name!r} has no start positions")
        if self.start != "spec" and self.spec.arena is None and self.spec.start is None:
            raise ValueError(f"start={self.start!r}: the formation {self.spec.name!r} has no arena for random starts")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={self.render_mode!r}: must be None or one of {RENDER_MODES}")
        set_ = object.__setattr__
        set_(self, "max_cycles", _count(self.max_cycles, "max_cycles", 1))
        set_(self, "dt", _positive(self.dt, "dt"))
        set_(self, "v_max", _positive(self.v_max, "v_max"))
        set_(self, "success_tolerance", _positive(self.success_tolerance, "success_tolerance"))
        set_(self, "collision_penalty", _non_negative(self.collision_penalty, "collision_penalty"))
        set_(self, "success_bonus", _non_negative(self.success_bonus, "success_bonus"))
        k = _count(self.max_sensed, "max_sensed", 1)
        if k > self.spec.num_robots - 1:
            raise ValueError(f"max_sensed={k}: must be <= num_robots - 1 = {self.spec.num_robots - 1}")
        set_(self, "max_sensed", k)
        lengths = np.linalg.norm(self.spec.offset_array, axis=1)
        set_(self, "length_scale", float(np.median(lengths)))

    @property
    def num_robots(self) -> int:
        return self.spec.num_robots

    @property
    def zone_radius(self) -> float:
        """Centre distance where robot-robot repulsion switches off, ``sqrt(d + 4 r_a^2)``."""
        return float(self.spec.repulsion.zone_radius(2 * self.spec.robot_radius))

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> FormationConfig:
        """Resolve ``formation_v0.parallel_env`` keyword arguments (see :data:`DEFAULT_KWARGS`).

        Unknown keys raise ``ValueError``. Defaults derived from the spec: ``v_max = length_scale`` per time
        unit; ``dt`` from :func:`default_dt`; ``max_cycles`` from :func:`default_max_cycles`;
        ``max_sensed`` from :func:`max_sensed_bound`.
        """
        args = formation_kwargs(kwargs, DEFAULT_KWARGS)
        formation = args["formation"]
        seed = args["formation_seed"]
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"formation_seed={seed!r}: must be None or an integer >= 0")
        spec = formation_spec(formation, args["num_robots"], None if seed is None else int(seed))
        lengths = np.linalg.norm(spec.offset_array, axis=1)
        scale = float(np.median(lengths))
        v_max = scale if args["v_max"] is None else args["v_max"]
        dt = default_dt(spec, _positive(v_max, "v_max")) if args["dt"] is None else args["dt"]
        max_cycles = args["max_cycles"]
        if max_cycles is None:
            max_cycles = default_max_cycles(spec, _positive(v_max, "v_max") * _positive(dt, "dt"))
        k = args["max_sensed"]
        if k is None:
            k = max_sensed_bound(spec.sensing_range, spec.robot_radius, spec.num_robots)
        return cls(
            spec=spec,
            reward=args["reward"],
            max_cycles=max_cycles,
            dt=dt,
            v_max=v_max,
            success_tolerance=args["success_tolerance"],
            collision_penalty=args["collision_penalty"],
            success_bonus=args["success_bonus"],
            max_sensed=k,
            start=args["start"],
            render_mode=args["render_mode"],
        )
