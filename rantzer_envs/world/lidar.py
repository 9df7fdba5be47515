"""The lidar of RantzerNav: ranges of rays from the robot centre to discs and arena walls (batched numpy).

One kernel for the single env (``B = 1``) and the batched env. A ray from ``q`` along the unit vector
``u = (cos a, sin a)`` meets the disc ``(c, r)`` at the smallest root ``t >= 0`` of ``|m + t u|^2 = r^2``,
``m = q - c``: with ``b = m . u`` and ``C = |m|^2 - r^2 > 0`` it is ``t = C / (-b + sqrt(b^2 - C))`` (the
cancellation-free root), a hit iff ``b < 0`` and ``b^2 >= C``. A robot inside an arena ``[lo, hi]`` meets the
wall ``x = hi_x`` at ``t = (hi_x - x) / u_x`` for ``u_x > 0``, and likewise the other three. Ranges are capped
at ``max_range``. ``tests/envs/test_nav_lidar.py`` checks them against pymunk ray casts.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.validation import as_int

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Entries of the ``(rows, C, R)`` work arrays processed at a time (bounds the memory of large batches).
CHUNK = 1 << 18


def ray_angles(num_rays: int) -> FloatArray:
    """``num_rays`` angles evenly spaced from 0 (radians), ``(R,)``; at least one ray."""
    num_rays = as_int(num_rays, "num_rays", minimum=1)
    return np.linspace(0.0, 2.0 * math.pi, int(num_rays), endpoint=False)


def lidar(
    q: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    radius: FloatArray,
    mask: BoolArray,
    lo: FloatArray,
    hi: FloatArray,
    has_arena: BoolArray,
    angles: FloatArray,
    max_range: float,
) -> FloatArray:
    """Lidar ranges ``(B, R)`` of robots at ``q`` ``(B, 2)``.

    Parameters
    ----------
    q : array, shape (B, 2)
        Ray origins (robot centres), inside the arena where ``has_arena``.
    cx, cy, radius, mask : arrays, shape (B, C)
        Candidate discs of each robot (the radii the rays stop at: the obstacles' own, not inflated) and
        which are valid; the candidates must include every disc within ``max_range``.
    lo, hi : arrays, shape (B, 2)
        Arena corners; ``has_arena`` ``(B,)`` says whether the row has walls.
    angles : array, shape (R,)
        Ray directions (radians, world frame).
    max_range : float
        Range of a ray that hits nothing (``> 0``).

    Returns
    -------
    ndarray, shape (B, R)
        Distance from ``q`` to the first surface along each ray, at most ``max_range``; 0 for a ray whose
        origin lies inside a disc.
    """
    if not (math.isfinite(max_range) and max_range > 0.0):
        raise ValueError(f"max_range={max_range!r}: must be a finite number > 0")
    ux = np.cos(angles)
    uy = np.sin(angles)
    n = q.shape[0]
    out = np.full((n, ux.shape[0]), float(max_range))
    x = q[:, 0:1]
    y = q[:, 1:2]
    with np.errstate(divide="ignore", invalid="ignore"):
        for pos, u, k in ((x, ux, 0), (y, uy, 1)):
            t_hi = (hi[:, k : k + 1] - pos) / u
            t_lo = (lo[:, k : k + 1] - pos) / u
            t = np.where(u > 0.0, t_hi, np.where(u < 0.0, t_lo, np.inf))
            np.minimum(out, np.where(has_arena[:, None], t, np.inf), out=out)
    c = cx.shape[1]
    if c:
        step = max(1, CHUNK // max(1, c * ux.shape[0]))
        for start in range(0, n, step):
            rows = slice(start, start + step)
            _discs(out[rows], q[rows], cx[rows], cy[rows], radius[rows], mask[rows], ux, uy)
    return out


def _discs(
    out: FloatArray,
    q: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    radius: FloatArray,
    mask: BoolArray,
    ux: FloatArray,
    uy: FloatArray,
) -> None:
    """Lower ``out`` ``(b, R)`` to the ray-disc hits of the candidate discs ``(b, C)`` (in place)."""
    mx = q[:, 0:1] - cx
    my = q[:, 1:2] - cy
    cc = mx * mx + my * my - radius * radius  # > 0 outside the disc
    bm = -(mx[:, :, None] * ux + my[:, :, None] * uy)  # -b, (b, C, R)
    disc = bm * bm - cc[:, :, None]
    hit = mask[:, :, None] & (bm > 0.0) & (disc >= 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(hit, cc[:, :, None] / (bm + np.sqrt(np.where(hit, disc, 0.0))), np.inf)
    inside = mask & (cc <= 0.0)
    t = np.where(inside[:, :, None], 0.0, t)
    np.minimum(out, t.min(axis=1), out=out)
