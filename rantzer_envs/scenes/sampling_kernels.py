"""The compiled (numba) twin of :func:`~rantzer_envs.scenes.sampling.place_discs`: the same rounds, one try at
a time, each tested only against the kept discs of the 3 x 3 grid cells around it (the cell exceeds every
interaction distance, so the decisions are those of the full scan, and the floats the same: no ``fastmath``).
A try is made from its uniforms when the rounds reach it, by the arithmetic of
:func:`~rantzer_envs.scenes.sampling.make_tries` (the direction's cosine and sine by the C library's ``cos`` and
``sin``, as Python's ``math`` computes them), so the tries the rounds never read cost nothing.

This module imports numba: import it only when numba is installed
(:func:`~rantzer_envs.envs.nav.compiled.compiled_placer`).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from rantzer_envs.scenes.sampling import MIN_GAP, ROUND_DIVISOR, UNIFORMS_PER_TRY, PlacementRule, SceneSpec

_jit = numba.njit(cache=True, error_model="numpy")
#: The 3 x 3 cells around a try's own, its own first (the order of the tests decides nothing, only how soon a
#: rejected try stops).
_AROUND_X = np.array([0, -1, 1, 0, 0, -1, -1, 1, 1])
_AROUND_Y = np.array([0, 0, 0, -1, 1, -1, 1, -1, 1])


def place_discs_compiled(
    u: NDArray[np.float64], spec: SceneSpec, m: int, rule: PlacementRule
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """:func:`~rantzer_envs.scenes.sampling.place_discs`, compiled (the same outputs, bit for bit)."""
    n = u.shape[0]
    if u.ndim != 3 or u.shape[2] != UNIFORMS_PER_TRY:
        raise ValueError(f"u: must have shape (n, T, {UNIFORMS_PER_TRY}), got {u.shape}")
    cx, cy, rad = np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, m))
    kept = np.zeros(n, dtype=np.int64)
    x0, y0, x1, y1 = rule.arena
    nx = int((x1 - x0) / rule.cell) + 1
    ny = int((y1 - y0) / rule.cell) + 1
    r0, r1 = spec.radius_range
    g0, g1 = spec.narrow_gap_range
    narrow_prob = -1.0 if spec.disjoint_zones else float(spec.narrow_gap_prob)  # -1: no narrow pairs
    place: Any = _place  # a numba dispatcher (untyped for mypy)
    place(
        np.ascontiguousarray(u, dtype=np.float64),
        float(r0),
        float(r1),
        narrow_prob,
        float(g0),
        float(g1),
        float(spec.robot_radius),
        float(spec.repulsion.d),
        m,
        x0,
        y0,
        x1,
        y1,
        rule.disjoint,
        rule.limit,
        rule.cell,
        nx,
        ny,
        MIN_GAP,
        ROUND_DIVISOR,
        cx,
        cy,
        rad,
        kept,
    )
    return cx, cy, rad, kept


@_jit
def _place(
    u: np.ndarray,
    r0: float,
    r1: float,
    narrow_prob: float,
    g0: float,
    g1: float,
    rho: float,
    d: float,
    m: int,
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    disjoint: bool,
    limit: int,
    cell: float,
    nx: int,
    ny: int,
    min_gap: float,
    divisor: int,
    cx: np.ndarray,
    cy: np.ndarray,
    rad: np.ndarray,
    kept: np.ndarray,
) -> None:  # pragma: no cover - compiled
    n, t_max = u.shape[0], u.shape[1]
    two_pi = 2.0 * math.pi
    head = np.empty(nx * ny, dtype=np.int64)
    nxt = np.empty(max(m, 1), dtype=np.int64)
    zone = np.empty(max(m, 1))
    degree = np.zeros(max(m, 1), dtype=np.int64)
    count = np.zeros(max(m, 1), dtype=np.int64)  # tries of this round that may be kept touching each disc
    lim = max(limit, 0) + 1
    touched = np.empty((t_max, lim), dtype=np.int64)
    ntouch = np.zeros(t_max, dtype=np.int64)
    px_ = np.empty(t_max)
    py_ = np.empty(t_max)
    r_ = np.empty(t_max)
    tz_ = np.empty(t_max)
    valid = np.zeros(t_max, dtype=np.bool_)
    for b in range(n):
        head[:] = -1
        degree[:] = 0
        k = 0
        t = 0
        while k < m and t < t_max:
            k0 = k
            size = min(max(1, k0 // divisor), t_max - t)
            for ell in range(size):  # pass 1: each try against the discs kept before the round
                c = t + ell
                # the try of make_tries: radius, narrow-pair test, then free position or narrow pair
                r = r0 + (r1 - r0) * u[b, c, 0]
                inflated = r + rho
                tz = math.sqrt(d + inflated * inflated)
                if u[b, c, 1] < narrow_prob and k0 > 0:
                    base = min(int(u[b, c, 2] * k0), k0 - 1)
                    angle = two_pi * u[b, c, 3]
                    dist = (rad[b, base] + r) + (g0 + (g1 - g0) * u[b, c, 4])
                    px = cx[b, base] + dist * math.cos(angle)
                    py = cy[b, base] + dist * math.sin(angle)
                else:
                    px = x0 + r + (x1 - x0 - 2.0 * r) * u[b, c, 2]
                    py = y0 + r + (y1 - y0 - 2.0 * r) * u[b, c, 3]
                px_[c] = px
                py_[c] = py
                r_[c] = r
                tz_[c] = tz
                ntouch[c] = 0
                valid[c] = False
                if px - r < x0 or px + r > x1 or py - r < y0 or py + r > y1:
                    continue
                ix = int((px - x0) / cell)
                iy = int((py - y0) / cell)
                ok = True
                nt = 0
                for q9 in range(9):  # the try's own cell first: a rejected try meets its rival sooner
                    gx = ix + _AROUND_X[q9]
                    gy = iy + _AROUND_Y[q9]
                    if ok and 0 <= gx < nx and 0 <= gy < ny:
                        j = head[gx * ny + gy]
                        while j >= 0 and ok:
                            ex = px - cx[b, j]
                            ey = py - cy[b, j]
                            d2 = ex * ex + ey * ey
                            zr = tz + zone[j]
                            reach = zr if disjoint else (r + rad[b, j]) + min_gap
                            if d2 <= reach * reach:
                                ok = False
                            elif limit >= 0 and d2 < zr * zr:
                                if nt < lim:
                                    touched[c, nt] = j
                                nt += 1
                            j = nxt[j]
                if not ok or (limit >= 0 and nt > limit):
                    continue
                ntouch[c] = nt
                fine = True
                for q in range(nt):
                    j = touched[c, q]
                    if degree[j] + count[j] >= limit:
                        fine = False
                for q in range(nt):
                    count[touched[c, q]] += 1
                valid[c] = fine
            for ell in range(size):  # the counts were for this round only
                c = t + ell
                for q in range(ntouch[c]):
                    count[touched[c, q]] = 0
            for ell in range(size):  # pass 2: greedy against the discs kept earlier in the round
                c = t + ell
                if not valid[c] or k == m:
                    continue
                px = px_[c]
                py = py_[c]
                r = r_[c]
                tz = tz_[c]
                ix = int((px - x0) / cell)
                iy = int((py - y0) / cell)
                ok = True
                for q9 in range(9):
                    gx = ix + _AROUND_X[q9]
                    gy = iy + _AROUND_Y[q9]
                    if ok and 0 <= gx < nx and 0 <= gy < ny:
                        j = head[gx * ny + gy]
                        while j >= k0 and ok:  # the lists run newest first: stop at the older discs
                            ex = px - cx[b, j]
                            ey = py - cy[b, j]
                            d2 = ex * ex + ey * ey
                            zr = tz + zone[j]
                            reach = zr if disjoint else (r + rad[b, j]) + min_gap
                            if d2 <= reach * reach or (limit >= 0 and d2 < zr * zr):
                                ok = False
                            j = nxt[j]
                if not ok:
                    continue
                cx[b, k] = px
                cy[b, k] = py
                rad[b, k] = r
                zone[k] = tz
                degree[k] = ntouch[c]
                for q in range(ntouch[c]):
                    degree[touched[c, q]] += 1
                h = ix * ny + iy
                nxt[k] = head[h]
                head[h] = k
                k += 1
            t += size
        kept[b] = k


def first_ends_compiled(
    first: NDArray[np.float64],
    cx: NDArray[np.float64],
    cy: NDArray[np.float64],
    r2: NDArray[np.float64],
    d: float,
    far: float,
    box: tuple[float, float, float, float],
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """The first round of the goal and start search of :func:`~rantzer_envs.scenes.sampling.draw_scenes`
    (its points ``first`` ``(n, 2 POINTS)``), compiled: ``ends`` ``(n, 2, 2)``, which scenes found a goal and
    which found both (the same floats as the numpy round: no ``fastmath``)."""
    n = first.shape[0]
    ends = np.zeros((n, 2, 2))
    has_goal = np.zeros(n, dtype=np.bool_)
    found = np.zeros(n, dtype=np.bool_)
    x0, y0, wx, wy = box
    search: Any = _first_ends  # a numba dispatcher (untyped for mypy)
    search(
        np.ascontiguousarray(first),
        np.ascontiguousarray(cx),
        np.ascontiguousarray(cy),
        np.ascontiguousarray(r2),
        d,
        far,
        x0,
        y0,
        wx,
        wy,
        ends,
        has_goal,
        found,
    )
    return ends, has_goal, found


@_jit
def _first_ends(
    first: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    r2: np.ndarray,
    d: float,
    far: float,
    x0: float,
    y0: float,
    wx: float,
    wy: float,
    ends: np.ndarray,
    has_goal: np.ndarray,
    found: np.ndarray,
) -> None:  # pragma: no cover - compiled
    n, width = first.shape
    m = cx.shape[1]
    far2 = far * far
    for i in range(n):
        for j in range(width // 2):
            px = x0 + wx * first[i, 2 * j]
            py = y0 + wy * first[i, 2 * j + 1]
            free = True
            for o in range(m):
                ex = px - cx[i, o]
                ey = py - cy[i, o]
                if ex * ex + ey * ey - r2[i, o] < d:
                    free = False
                    break
            if not free:
                continue
            if not has_goal[i]:
                ends[i, 0, 0] = px
                ends[i, 0, 1] = py
                has_goal[i] = True
                continue
            dx = px - ends[i, 0, 0]
            dy = py - ends[i, 0, 1]
            if dx * dx + dy * dy >= far2:
                ends[i, 1, 0] = px
                ends[i, 1, 1] = py
                found[i] = True
                break


def first_free_compiled(space: Any, px: NDArray[np.float64], py: NDArray[np.float64]) -> NDArray[np.int64]:
    """The index of the first free point of each row of ``px, py`` ``(n, P)`` in the
    :class:`~rantzer_envs.scenes.sampling.FreeSpace` ``space`` (-1: none), compiled: the decisions of
    :meth:`~rantzer_envs.scenes.sampling.FreeSpace.free` (the same floats: no ``fastmath``)."""
    out = np.full(px.shape[0], -1, dtype=np.int64)
    search: Any = _first_free  # a numba dispatcher (untyped for mypy)
    if space._table is None:
        table = np.stack((space._cx, space._cy, space._r2))[None, :, :]  # one cell holding every disc
        grid = (0.0, 0.0, 1.0, 0, 0, False)
    else:
        table = space._table
        grid = (float(space.origin[0]), float(space.origin[1]), float(space.cell), int(space.nx), int(space.ny), True)
    search(np.ascontiguousarray(px), np.ascontiguousarray(py), np.ascontiguousarray(table), *grid, space.d, out)
    return out


@_jit
def _first_free(
    px: np.ndarray,
    py: np.ndarray,
    table: np.ndarray,
    ox: float,
    oy: float,
    cell: float,
    nx: int,
    ny: int,
    gridded: bool,
    d: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    n, points = px.shape
    width = table.shape[2]
    for i in range(n):
        for j in range(points):
            x = px[i, j]
            y = py[i, j]
            c = 0
            if gridded:
                fx = np.floor((x - ox) / cell) + 1
                fy = np.floor((y - oy) / cell) + 1
                if fx >= 0 and fx < nx and fy >= 0 and fy < ny:
                    c = int(fx * ny + fy)
                else:
                    c = nx * ny
            free = True
            for k in range(width):
                ex = x - table[c, 0, k]
                ey = y - table[c, 1, k]
                if ex * ex + ey * ey - table[c, 2, k] < d:
                    free = False
                    break
            if free:
                out[i] = j
                break
