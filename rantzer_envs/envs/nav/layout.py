"""The named layout of RantzerNav observations: field -> slice, encode, decode, bounds and the observation mode.

Both envs build their observations with :meth:`NavObservationLayout.encode` (batched) or
:meth:`NavObservationLayout.encode_xy` (one robot, plain floats), and policies read them back with
:meth:`NavObservationLayout.decode`. The layout carries the observation mode, so a consumer that needs the
obstacle table checks :meth:`NavObservationLayout.require` instead of decoding a lidar vector of the same size.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.envs.nav.config import NavConfig

#: Columns of one obstacle-table row.
OBSTACLE_COLUMNS = ("dx", "dy", "radius", "valid")
#: Columns of one wall row (version 1 table mode).
WALL_COLUMNS = ("dx", "dy", "valid")
#: The four walls, in the order of the wall rows.
WALL_NAMES = ("x_min", "x_max", "y_min", "y_max")
OBSERVATION_MODES = ("table", "lidar")
#: Entries of the goal offset ``(dx, dy)`` at the start of every observation.
GOAL_SIZE = 2
#: Entries of one obstacle row and of one wall row.
ROW = len(OBSTACLE_COLUMNS)
WALL_ROW = len(WALL_COLUMNS)


def make_layout(config: NavConfig) -> NavObservationLayout:
    """The observation layout of a config: version 1 table mode has the wall rows."""
    walls = config.version >= 1 and config.observation_mode == "table"
    return NavObservationLayout(config.observation_mode, config.max_obstacles, config.num_rays, walls)


@dataclass(frozen=True)
class NavObservationLayout:
    """Where each field sits in the flat ``float32`` observation.

    ``table`` mode: ``[goal_dx, goal_dy, (dx, dy, radius, valid) x K]`` and, with ``walls``,
    ``(dx, dy, valid) x 4`` after it. Obstacle rows are nearest first, unused rows all zero; ``dx, dy`` are
    ``q_o - q``, ``radius`` is the obstacle radius **inflated by the robot radius**,
    ``R_o = r_o + robot_radius`` (what ``beta_o`` uses), ``valid`` is 1 for a sensed obstacle. Wall rows are
    the offset from ``q`` to the nearest point of the walls ``x = x_min, x = x_max, y = y_min, y = y_max``,
    ``valid`` 1 when the robot disc is within the sensing range of that wall (else the row is zero).
    ``lidar`` mode: ``[goal_dx, goal_dy, range x num_rays]``.

    Parameters
    ----------
    mode : {"table", "lidar"}
    max_obstacles : int
        ``K`` (table mode).
    num_rays : int
        Lidar rays (lidar mode).
    walls : bool
        Table mode: the four wall rows follow the obstacle rows (``RantzerNav-v1``).
    """

    mode: str
    max_obstacles: int = 0
    num_rays: int = 0
    walls: bool = False

    def __post_init__(self) -> None:
        if self.mode not in OBSERVATION_MODES:
            raise ValueError(f"mode={self.mode!r}: must be one of {OBSERVATION_MODES}")
        if self.walls and self.mode != "table":
            raise ValueError("walls=True: wall rows exist in 'table' mode only (lidar rays see the walls)")

    @property
    def size(self) -> int:
        """Length of the flat observation."""
        if self.mode == "lidar":
            return GOAL_SIZE + self.num_rays
        return GOAL_SIZE + ROW * self.max_obstacles + (WALL_ROW * len(WALL_NAMES) if self.walls else 0)

    @property
    def slices(self) -> dict[str, slice]:
        """Field name -> slice of the flat observation."""
        goal = slice(0, GOAL_SIZE)
        if self.mode == "lidar":
            return {"goal": goal, "lidar": slice(GOAL_SIZE, self.size)}
        end = GOAL_SIZE + ROW * self.max_obstacles
        out = {"goal": goal, "obstacles": slice(GOAL_SIZE, end)}
        if self.walls:
            out["walls"] = slice(end, self.size)
        return out

    def require(self, mode: str, who: str) -> None:
        """Raise ``ValueError`` unless this layout is in ``mode`` (``who`` names the consumer)."""
        if self.mode != mode:
            raise ValueError(
                f"{who}: needs observation_mode={mode!r}, but the observations are in {self.mode!r} mode "
                f"({self.size} floats: {', '.join(self.slices)}); build the env with observation_mode={mode!r}"
            )

    # -- bounds ----------------------------------------------------------------------------------------------
    def observation_space(
        self, position_bound: float, sensing_range: float, lidar_range: float, local: bool = False
    ) -> gym.spaces.Box:
        """The ``float32`` Box: goal within ``position_bound``; obstacle centres within the sensing range
        (``local=False``, version 0: sensed by centre distance) or within ``position_bound`` (``local=True``,
        sensed by surface distance, so a centre may lie farther); walls within ``position_bound``."""
        low = np.zeros(self.size, dtype=np.float32)
        high = np.zeros(self.size, dtype=np.float32)
        low[0:2], high[0:2] = -position_bound, position_bound
        if self.mode == "lidar":
            high[2:] = lidar_range
            return gym.spaces.Box(low=low, high=high, dtype=np.float32)
        reach = position_bound if local else sensing_range
        rows = self.slices["obstacles"]
        low[rows] = np.tile(np.array([-reach, -reach, 0.0, 0.0], dtype=np.float32), self.max_obstacles)
        high[rows] = np.tile(np.array([reach, reach, reach, 1.0], dtype=np.float32), self.max_obstacles)
        if self.walls:
            walls = self.slices["walls"]
            n = len(WALL_NAMES)
            low[walls] = np.tile(np.array([-position_bound, -position_bound, 0.0], dtype=np.float32), n)
            high[walls] = np.tile(np.array([position_bound, position_bound, 1.0], dtype=np.float32), n)
        return gym.spaces.Box(low=low, high=high, dtype=np.float32)

    # -- encoding --------------------------------------------------------------------------------------------
    def encode_xy(
        self,
        gx: float,
        gy: float,
        rows: Sequence[tuple[float, float, float]] = (),
        walls: Sequence[float] = (),
        wall_mask: Sequence[bool] = (),
        lidar: Sequence[float] = (),
    ) -> NDArray[np.float32]:
        """One observation from plain floats: ``rows`` ``(dx, dy, R)`` nearest first (at most ``K``),
        ``walls`` ``[dx0, dy0, ..., dx3, dy3]`` with ``wall_mask``, or the ``lidar`` ranges."""
        buf = [gx, gy]
        if self.mode == "lidar":
            buf += lidar
        else:
            for dx, dy, r in rows:
                buf += (dx, dy, r, 1.0)
            buf += [0.0] * (4 * (self.max_obstacles - len(rows)))
            if self.walls:
                w = walls
                m0, m1, m2, m3 = wall_mask
                buf += (w[0], w[1], float(m0), w[2], w[3], float(m1), w[4], w[5], float(m2), w[6], w[7], float(m3))
        return np.array(buf, dtype=np.float32)

    def encode(
        self,
        goal: NDArray[np.float64],
        offset: NDArray[np.float64] | None = None,
        radius: NDArray[np.float64] | None = None,
        mask: NDArray[np.bool_] | None = None,
        wall_offset: NDArray[np.float64] | None = None,
        wall_mask: NDArray[np.bool_] | None = None,
        lidar: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float32]:
        """Observations ``(B, size)`` from arrays: ``goal`` ``(B, 2)``; table mode ``offset`` ``(B, K, 2)``,
        ``radius`` and ``mask`` ``(B, K)`` (zero where masked), ``wall_offset`` ``(B, 4, 2)`` and ``wall_mask``
        ``(B, 4)``; lidar mode ``lidar`` ``(B, num_rays)``."""
        n = goal.shape[0]
        out = np.empty((n, self.size), dtype=np.float32)
        out[:, 0:2] = goal
        if self.mode == "lidar":
            assert lidar is not None
            out[:, 2:] = lidar
            return out
        assert offset is not None and radius is not None and mask is not None
        rows = out[:, self.slices["obstacles"]].reshape(n, self.max_obstacles, ROW)
        rows[:, :, 0:2] = offset
        rows[:, :, 2] = radius
        rows[:, :, 3] = mask
        if self.walls:
            assert wall_offset is not None and wall_mask is not None
            w = out[:, self.slices["walls"]].reshape(n, len(WALL_NAMES), WALL_ROW)
            w[:, :, 0:2] = wall_offset
            w[:, :, 2] = wall_mask
        return out

    def table_views(self, buf: NDArray[Any]) -> tuple[NDArray[Any], ...]:
        """Views of a ``(B, size)`` table-mode buffer: goal ``(B, 2)``, obstacle rows ``(B, K, 4)`` (columns
        :data:`OBSTACLE_COLUMNS`) and, with walls, wall rows ``(B, 4, 3)`` (columns :data:`WALL_COLUMNS`).

        The batched env senses straight into these views of its (float32) observation buffer.
        """
        self.require("table", "NavObservationLayout.table_views")
        n = buf.shape[0]
        end = GOAL_SIZE + ROW * self.max_obstacles  # the bounds of `slices`, without building it
        views = [buf[:, 0:GOAL_SIZE], buf[:, GOAL_SIZE:end].reshape(n, self.max_obstacles, ROW)]
        if self.walls:
            views.append(buf[:, end : end + len(WALL_NAMES) * WALL_ROW].reshape(n, len(WALL_NAMES), WALL_ROW))
        return tuple(views)

    # -- decoding --------------------------------------------------------------------------------------------
    def decode(self, obs: ArrayLike) -> dict[str, NDArray[Any]]:
        """Split observations ``(..., size)`` into named arrays (float64 copies).

        Returns
        -------
        dict
            ``goal`` ``(..., 2)`` (``q* - q``); table mode: ``obstacle_offset`` ``(..., K, 2)`` (``q_o - q``),
            ``obstacle_radius`` ``(..., K)`` (inflated), ``obstacle_valid`` ``(..., K)`` (bool), and with
            walls ``wall_offset`` ``(..., 4, 2)``, ``wall_valid`` ``(..., 4)``; lidar mode: ``lidar``
            ``(..., num_rays)``.
        """
        a = np.asarray(obs, dtype=np.float64)
        if a.shape[-1:] != (self.size,):
            raise ValueError(
                f"obs: last axis must have length {self.size} for this {self.mode!r} layout, got shape {a.shape}"
            )
        out: dict[str, NDArray[Any]] = {"goal": a[..., 0:2].copy()}
        if self.mode == "lidar":
            out["lidar"] = a[..., 2:].copy()
            return out
        rows = a[..., self.slices["obstacles"]].reshape(*a.shape[:-1], self.max_obstacles, ROW)
        out["obstacle_offset"] = rows[..., 0:2].copy()
        out["obstacle_radius"] = rows[..., 2].copy()
        out["obstacle_valid"] = rows[..., 3] > 0.5
        if self.walls:
            w = a[..., self.slices["walls"]].reshape(*a.shape[:-1], len(WALL_NAMES), WALL_ROW)
            out["wall_offset"] = w[..., 0:2].copy()
            out["wall_valid"] = w[..., 2] > 0.5
        return out
