"""The named layout of RantzerNav observations (field -> slice) and its decoder, used by policies."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Columns of one obstacle-table row.
OBSTACLE_COLUMNS = ("dx", "dy", "radius", "valid")


@dataclass(frozen=True)
class NavObservationLayout:
    """Where each field sits in the flat ``float32`` observation.

    ``table`` mode: ``[goal_dx, goal_dy, (dx, dy, radius, valid) x K]``, rows sorted by centre distance
    (nearest first, ties by obstacle index), unused rows all zero. ``dx, dy`` are ``q_o - q``, ``radius`` is
    the obstacle radius **inflated by the robot radius**, ``R_o = r_o + robot_radius`` (what ``beta_o``
    uses), ``valid`` is 1 for a sensed obstacle. ``lidar`` mode: ``[goal_dx, goal_dy, range x num_rays]``.

    Parameters
    ----------
    mode : {"table", "lidar"}
    max_obstacles : int
        ``K`` (table mode).
    num_rays : int
        Lidar rays (lidar mode).
    """

    mode: str
    max_obstacles: int = 0
    num_rays: int = 0

    @property
    def size(self) -> int:
        """Length of the flat observation."""
        return 2 + (4 * self.max_obstacles if self.mode == "table" else self.num_rays)

    @property
    def slices(self) -> dict[str, slice]:
        """Field name -> slice of the flat observation."""
        rest = "obstacles" if self.mode == "table" else "lidar"
        return {"goal": slice(0, 2), rest: slice(2, self.size)}

    def decode(self, obs: ArrayLike) -> dict[str, NDArray[Any]]:
        """Split observations ``(..., size)`` into named arrays (float64 copies).

        Returns
        -------
        dict
            ``goal`` ``(..., 2)`` (``q* - q``); table mode: ``obstacle_offset`` ``(..., K, 2)`` (``q_o - q``),
            ``obstacle_radius`` ``(..., K)`` (inflated), ``obstacle_valid`` ``(..., K)`` (bool);
            lidar mode: ``lidar`` ``(..., num_rays)``.
        """
        a = np.asarray(obs, dtype=np.float64)
        if a.shape[-1:] != (self.size,):
            raise ValueError(f"obs: last axis must have length {self.size} for this layout, got shape {a.shape}")
        out: dict[str, NDArray[Any]] = {"goal": a[..., 0:2].copy()}
        if self.mode == "table":
            rows = a[..., 2:].reshape(*a.shape[:-1], self.max_obstacles, 4)
            out["obstacle_offset"] = rows[..., 0:2].copy()
            out["obstacle_radius"] = rows[..., 2].copy()
            out["obstacle_valid"] = rows[..., 3] > 0.5
        else:
            out["lidar"] = a[..., 2:].copy()
        return out
