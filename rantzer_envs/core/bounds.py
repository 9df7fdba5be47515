"""The paper's gain bounds (6) and (11), exactly as docs/theory.md, "The gain bounds", defines them."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rantzer_envs.core.profile import FloatArray, RepulsiveProfile

#: The paper's controllers run at this factor times their gain bound: ``k_a = 1.1 M m1`` (bound (6)) and
#: ``k_f = 1.1 x`` bound (11); ``analytic:paper``, the auditor's default gain and Figure 1 all use it.
PAPER_GAIN_FACTOR = 1.1


def _robot_radius(value: float) -> float:
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"robot_radius={value!r}: must be a finite number >= 0")
    return float(value)


def _radii(radii: ArrayLike) -> FloatArray:
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(r) & (r > 0)):
        raise ValueError(f"radii={r.tolist()!r}: every obstacle radius must be finite and > 0")
    return r


def m1(profile: RepulsiveProfile, radii: ArrayLike, robot_radius: float = 0.0) -> float:
    """``m1 = max_o max_{beta in (c, d]} -pi'(beta) - (beta + R_o^2) pi''(beta)``, ``R_o = r_o + robot_radius``.

    Maximised over the (inflated) obstacle radii (docs/theory.md, "Smaller errata"). 0 when there are no obstacles.
    """
    inflated = _radii(radii) + _robot_radius(robot_radius)
    return max((profile.trace_gap(float(r)) for r in np.unique(inflated)), default=0.0)


def gain_bound_single(profile: RepulsiveProfile, radii: ArrayLike, robot_radius: float = 0.0) -> float:
    """Bound (6): ``k_a > M m1`` with ``M`` the number of obstacles."""
    count = np.asarray(radii).reshape(-1).size
    return count * m1(profile, radii, robot_radius)


def m2(profile: RepulsiveProfile, robot_radius: float) -> float:
    """``m2 = max_{beta in (c, d]} -pi'(beta) - (beta + 4 r_a^2) pi''(beta)``."""
    return profile.trace_gap(2.0 * _robot_radius(robot_radius))


def gain_bound_formation(profile: RepulsiveProfile, robot_radius: float, degrees: ArrayLike) -> float:
    """Bound (11): ``k_f > 2 m2 N (N - 1) / sum_j |N_j|`` with ``degrees = (|N_1|, ..., |N_N|)``, shape ``(N,)``."""
    deg = np.asarray(degrees, dtype=np.float64).reshape(-1)
    n = deg.size
    if n < 2 or not np.all(np.isfinite(deg) & (deg >= 0)) or float(np.sum(deg)) <= 0:
        raise ValueError(f"degrees={deg.tolist()!r}: need N >= 2 robots with degrees |N_j| >= 0 and at least one edge")
    return 2.0 * m2(profile, robot_radius) * n * (n - 1) / float(np.sum(deg))


def paper_gain(
    profile: RepulsiveProfile, radii: ArrayLike, robot_radius: float = 0.0, factor: float = PAPER_GAIN_FACTOR
) -> float:
    """The paper's gain ``k_a = factor x M m1`` (bound (6) times ``factor``; 0 without obstacles)."""
    return factor * gain_bound_single(profile, radii, robot_radius)
