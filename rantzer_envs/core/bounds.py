"""The paper's gain bounds (6) and (11), exactly as THEORY.md section 4 defines them."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rantzer_envs.core.profile import RepulsiveProfile


def m1(profile: RepulsiveProfile, radii: ArrayLike, robot_radius: float = 0.0) -> float:
    """``m1 = max_o max_{beta in (c, d]} -pi'(beta) - (beta + R_o^2) pi''(beta)``, ``R_o = r_o + robot_radius``.

    Maximised over the (inflated) obstacle radii (THEORY 6). 0 when there are no obstacles.
    """
    inflated = np.asarray(radii, dtype=np.float64).reshape(-1) + robot_radius
    return max((profile.trace_gap(float(r)) for r in np.unique(inflated)), default=0.0)


def gain_bound_single(profile: RepulsiveProfile, radii: ArrayLike, robot_radius: float = 0.0) -> float:
    """Bound (6): ``k_a > M m1`` with ``M`` the number of obstacles."""
    count = np.asarray(radii).reshape(-1).size
    return count * m1(profile, radii, robot_radius)


def m2(profile: RepulsiveProfile, robot_radius: float) -> float:
    """``m2 = max_{beta in (c, d]} -pi'(beta) - (beta + 4 r_a^2) pi''(beta)``."""
    return profile.trace_gap(2.0 * robot_radius)


def gain_bound_formation(profile: RepulsiveProfile, robot_radius: float, degrees: ArrayLike) -> float:
    """Bound (11): ``k_f > 2 m2 N (N - 1) / sum_j |N_j|`` with ``degrees = (|N_1|, ..., |N_N|)``."""
    deg = np.asarray(degrees, dtype=np.float64).reshape(-1)
    n = deg.size
    return 2.0 * m2(profile, robot_radius) * n * (n - 1) / float(np.sum(deg))
