"""The reference a batched policy row is checked against: the core's ``-grad phi`` at the robot."""

from __future__ import annotations

from typing import Any

import numpy as np

from rantzer_envs.core.navigation import grad_phi
from rantzer_envs.core.profile import RepulsiveProfile


def core_velocity(fields: dict[str, Any], i: int, k_a: float, repulsion: RepulsiveProfile) -> np.ndarray:
    """``-grad phi`` of row ``i`` of decoded observations, from its valid obstacle rows (robot at the origin)."""
    valid = fields["obstacle_valid"][i]
    return -grad_phi(
        np.zeros(2),
        fields["goal"][i],
        k_a,
        fields["obstacle_offset"][i][valid],
        fields["obstacle_radius"][i][valid],
        repulsion,
    )
