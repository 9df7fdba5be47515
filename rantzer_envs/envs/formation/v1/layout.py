"""The named observation layout of ``formation_v1``: field -> slice, the writable views, decode and bounds.

One observation per robot, its size independent of ``N`` and ``M``. ``table`` mode::

    errors (D, 2) | neighbour_valid (D) | robots (K, 3) | obstacles (K_o, 4) | walls (4, 3) | goal (2)

``lidar`` mode::

    errors (D, 2) | neighbour_valid (D) | lidar (R) | goal (2)

(``goal`` only for ``task="goal"``; with ``goal_flag`` the goal columns are there in both tasks and a flag
column ``goal_flag (1)`` follows them: 1 for the goal task, 0 for the shape task, whose goal columns stay 0, so
that one policy reads both tasks). Lengths are stored divided by the length scale ``L``; :meth:`decode`
multiplies them back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.formation.layout import field_slices

#: Columns of a sensed-robot row, an obstacle row and a wall row.
ROBOT_COLUMNS = ("dx", "dy", "valid")
OBSTACLE_COLUMNS = ("dx", "dy", "radius", "valid")
WALL_COLUMNS = ("dx", "dy", "valid")
#: The four walls, in the order of the wall rows.
WALL_NAMES = ("x_min", "x_max", "y_min", "y_max")


@dataclass(frozen=True)
class FormationV1Layout:
    """Where each field sits in one robot's flat ``float32`` observation.

    Parameters
    ----------
    mode : {"table", "lidar"}
    max_degree : int
        ``D``, neighbour slots: ``errors`` are ``q_i - q_j - c_ij`` for ``j in N_i`` (0 in padded slots).
    max_sensed : int
        ``K``: the nearest robots within the sensing range, rows ``(dx, dy, valid)`` with ``q_j - q_i``.
    max_obstacles : int
        ``K_o``: the nearest obstacles whose surface lies within the sensing range, rows
        ``(dx, dy, radius, valid)`` with ``q_o - q_i`` and the radius inflated by the robot radius.
    num_rays : int
        Lidar rays (lidar mode).
    goal : bool
        The offset ``q* + c_i - q_i`` to the robot's goal slot ends the observation.
    length_scale : float
        ``L``.
    goal_flag : bool
        The goal columns in both tasks (zeros without a goal), followed by the flag ``goal_flag`` (1 with a goal).
    """

    mode: str
    max_degree: int
    max_sensed: int
    max_obstacles: int
    num_rays: int
    goal: bool
    length_scale: float
    goal_flag: bool = False
    slices: dict[str, slice] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.mode not in ("table", "lidar"):
            raise ValueError(f"mode={self.mode!r}: must be 'table' or 'lidar'")
        d = self.max_degree
        sizes = {"errors": 2 * d, "neighbour_valid": d}
        if self.mode == "table":
            sizes |= {"robots": 3 * self.max_sensed, "obstacles": 4 * self.max_obstacles, "walls": 12}
        else:
            sizes["lidar"] = self.num_rays
        if self.goal or self.goal_flag:
            sizes["goal"] = 2
        if self.goal_flag:
            sizes["goal_flag"] = 1
        object.__setattr__(self, "slices", field_slices(sizes))

    @property
    def size(self) -> int:
        """Length of one observation."""
        return max(s.stop for s in self.slices.values())

    def require(self, mode: str, who: str) -> None:
        """Raise ``ValueError`` unless this layout is in ``mode`` (``who`` names the consumer)."""
        if self.mode != mode:
            raise ValueError(f"{who}: needs observation={mode!r}, but the env observes in {self.mode!r} mode")

    def frame_pairs(self) -> NDArray[np.intp]:
        """The flat indices ``(P, 2)`` of every ``(dx, dy)`` pair of a table observation (each edge error, each
        sensed-robot, obstacle and wall row's offset, and the goal): those a robot with a heading observes in
        its own frame (:func:`rantzer_envs.envs.nav.heading.rotate_pairs`; radii and flags are not rotated)."""
        self.require("table", "frame_pairs")
        s = self.slices
        firsts = [np.arange(s["errors"].start, s["errors"].stop, 2)]
        for name, width in (("robots", 3), ("obstacles", 4), ("walls", 3)):
            firsts.append(np.arange(s[name].start, s[name].stop, width))
        if "goal" in s:
            firsts.append(np.array([s["goal"].start]))
        first = np.concatenate(firsts).astype(np.intp)
        return np.stack([first, first + 1], axis=1)

    def views(self, buf: NDArray[Any]) -> dict[str, NDArray[Any]]:
        """Writable views of the fields of observations ``buf`` ``(R, size)``: ``errors (R, D, 2)``,
        ``neighbour_valid (R, D)``, ``robots (R, K, 3)``, ``obstacles (R, K_o, 4)``, ``walls (R, 4, 3)``,
        ``lidar (R, rays)``, ``goal (R, 2)`` (those of the mode)."""
        n = buf.shape[0]
        shapes = {
            "errors": (self.max_degree, 2),
            "neighbour_valid": (self.max_degree,),
            "robots": (self.max_sensed, 3),
            "obstacles": (self.max_obstacles, 4),
            "walls": (4, 3),
            "lidar": (self.num_rays,),
            "goal": (2,),
            "goal_flag": (1,),
        }
        return {name: buf[:, s].reshape(n, *shapes[name]) for name, s in self.slices.items()}

    def decode(self, obs: NDArray[np.floating]) -> dict[str, NDArray[Any]]:
        """Split observations ``(..., size)`` into named fields in length units (float64; flags as bool).

        Keys: ``errors (..., D, 2)``, ``neighbour_valid (..., D)``; table mode ``robots (..., K, 2)``,
        ``robots_valid (..., K)``, ``obstacles (..., K_o, 2)``, ``obstacle_radius (..., K_o)``,
        ``obstacles_valid (..., K_o)``, ``walls (..., 4, 2)``, ``walls_valid (..., 4)``; lidar mode
        ``lidar (..., R)``; with a goal ``goal (..., 2)``; with ``goal_flag`` also ``goal (..., 2)`` (zeros in the
        shape task) and ``goal_flag (...)`` (bool).
        """
        o = np.asarray(obs, dtype=np.float64)
        if o.shape[-1:] != (self.size,):
            raise ValueError(f"obs: last axis has length {o.shape[-1:]}, the layout needs {self.size}")
        lead = o.shape[:-1]
        s = self.slices
        scale = self.length_scale
        out: dict[str, NDArray[Any]] = {
            "errors": o[..., s["errors"]].reshape(*lead, self.max_degree, 2) * scale,
            "neighbour_valid": o[..., s["neighbour_valid"]] > 0.5,
        }
        if self.mode == "table":
            robots = o[..., s["robots"]].reshape(*lead, self.max_sensed, 3)
            obstacles = o[..., s["obstacles"]].reshape(*lead, self.max_obstacles, 4)
            walls = o[..., s["walls"]].reshape(*lead, 4, 3)
            out |= {
                "robots": robots[..., 0:2] * scale,
                "robots_valid": robots[..., 2] > 0.5,
                "obstacles": obstacles[..., 0:2] * scale,
                "obstacle_radius": obstacles[..., 2] * scale,
                "obstacles_valid": obstacles[..., 3] > 0.5,
                "walls": walls[..., 0:2] * scale,
                "walls_valid": walls[..., 2] > 0.5,
            }
        else:
            out["lidar"] = o[..., s["lidar"]] * scale
        if "goal" in s:
            out["goal"] = o[..., s["goal"]] * scale
        if "goal_flag" in s:
            out["goal_flag"] = o[..., s["goal_flag"].start] > 0.5
        return out

    def bounds(self, lidar_range: float, arena_span: float) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``(low, high)`` of the observation Box (float32, ``(size,)``): errors within twice the arena span
        ``sqrt(w^2 + h^2)`` (``|q_i - q_j|`` and ``|c_ij|`` each within it), the goal offset within it; sensed
        offsets within the arena span too (obstacles are sensed by surface distance, so a centre may lie
        farther than the range); flags in ``[0, 1]``; radii and lidar
        ranges in ``[0, span]`` and ``[0, lidar_range]`` (all widened by 1e-5 relative for float32 rounding)."""
        widen = 1.0 + 1e-5
        span = np.float32(arena_span / self.length_scale * widen)
        low = np.full(self.size, -span, dtype=np.float32)
        high = np.full(self.size, span, dtype=np.float32)
        s = self.slices
        low[s["errors"]], high[s["errors"]] = -2 * span, 2 * span
        low[s["neighbour_valid"]], high[s["neighbour_valid"]] = 0.0, 1.0
        if "goal_flag" in s:
            low[s["goal_flag"]], high[s["goal_flag"]] = 0.0, 1.0
        if self.mode == "table":
            for name, flag_cols in (("robots", (2,)), ("obstacles", (2, 3)), ("walls", (2,))):
                width = {"robots": 3, "obstacles": 4, "walls": 3}[name]
                idx = np.arange(s[name].start, s[name].stop).reshape(-1, width)
                for c in flag_cols:
                    low[idx[:, c]] = 0.0
                    high[idx[:, c]] = 1.0 if (name, c) != ("obstacles", 2) else span
        else:
            low[s["lidar"]] = 0.0
            high[s["lidar"]] = np.float32(lidar_range / self.length_scale * widen)
        return low, high
