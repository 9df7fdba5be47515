"""The scene seen by an offset point ``p = q + l e(theta)``: obstacle radii inflated by ``l`` (docs/theory.md,
"Robots that cannot move sideways").

A robot disc of radius ``r`` lies inside the disc of radius ``r + l`` about ``p``, so keeping ``p`` out of the
obstacles inflated by ``r + l`` keeps the robot out of them: the offset point is a holonomic point robot of
radius ``r + l`` in the same scene. The offset-point policy, its gains and ``rantzer audit --offset`` use this
scene.
"""

from __future__ import annotations

import math

import numpy as np

from rantzer_envs.scenes.model import NavScene
from rantzer_envs.validation import as_real


def offset_scene(scene: NavScene, offset: float) -> NavScene:
    """``scene`` for the offset point at the distance ``offset`` ahead of the robot: the robot radius
    ``r + offset``, the same obstacles, goal and arena, no start (the offset point's start depends on the
    heading).

    Raises ``ValueError`` naming ``offset`` when ``offset <= 0``, or when the robot radius ``r + offset`` puts
    the goal inside an obstacle or its repulsion zone (the offset is larger than the scene allows).
    """
    if not isinstance(scene, NavScene):
        raise ValueError(f"scene={scene!r}: must be a NavScene")
    lo = as_real(offset, "offset", minimum=0.0, strict=True)
    try:
        return NavScene(
            goal=scene.goal,
            repulsion=scene.repulsion,
            obstacles=scene.obstacles,
            robot_radius=scene.robot_radius + lo,
            arena=scene.arena,
            name=f"{scene.name}+offset{lo:g}",
        )
    except ValueError as err:
        raise ValueError(
            f"offset={offset!r}: too large for scene {scene.name!r}: with the robot radius "
            f"{scene.robot_radius:g} + {lo:g} {err}"
        ) from None


def max_offset(scene: NavScene) -> float:
    """The supremum of the offsets :func:`offset_scene` accepts for ``scene``: the goal stays clear of every
    obstacle's repulsion zone inflated by ``l``, ``|q* - c_o|^2 - (R_o + l)^2 >= d``, so ``l < min_o
    sqrt(|q* - c_o|^2 - d) - R_o`` (``R_o`` the inflated radius; ``inf`` without obstacles)."""
    if not isinstance(scene, NavScene):
        raise ValueError(f"scene={scene!r}: must be a NavScene")
    if not scene.obstacles:
        return math.inf
    gap = np.asarray(scene.goal, dtype=np.float64) - scene.centers
    far = np.einsum("ij,ij->i", gap, gap) - scene.repulsion.d
    return float(np.min(np.sqrt(np.maximum(far, 0.0)) - scene.inflated_radii))
