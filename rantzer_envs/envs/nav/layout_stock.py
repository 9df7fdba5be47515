"""Random scenes for many batch rows in one numpy pass, drawn ahead, with exactly the draws of ``sample_layout``.

:func:`~rantzer_envs.envs.nav.sampler.sample_layout` draws uniforms from a row's generator in blocks of
:data:`~rantzer_envs.envs.nav.sampler.BLOCK` (a fresh block per scene), and a scene of the small default
specs almost always fits in its first block. :func:`sample_layouts` runs the same rejection sampling on many
blocks at once, each block one scene, in lock-step over the blocks with the same floating-point operations
(``cos``, ``sin`` and the start-goal ``hypot`` of Python's ``math``, as the sampler); it flags the scenes that
need more than their block (or a rarer branch of the sampler), which ``sample_layout`` then finishes from that
very block and the generator. The scenes are therefore those of successive ``sample_layout`` calls
(``tests/envs/test_nav_layout_stock.py``).

A batched env resets a few rows per step, too few to pay for a numpy pass: :class:`LayoutStock` draws each
row's next scenes ahead, many rows at a time (:class:`~rantzer_envs.envs.nav.row_stock.RowStock`); a few rows
without a stocked scene draw theirs by ``sample_layout`` itself.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.envs.nav.row_stock import PicklesFast, RowStock
from rantzer_envs.envs.nav.sampler import BLOCK, GRID_MIN, MIN_GAP, WALL_MARGIN, Layout, sample_layout

FloatArray = NDArray[np.float64]
#: Points of a block tested for the goal and start in each round (most scenes find both in the first).
POINT_ROUNDS = (0, 8, 32, BLOCK // 2)
_TWO_PI = 2.0 * math.pi
#: Padding after each block, so a try may read past its block before it is flagged.
PAD = 8


class Layouts(NamedTuple):
    """``n`` sampled scenes as arrays: centres ``cx, cy`` and radii (not inflated) ``(n, M)``, goal and start
    ``(n, 2)``."""

    cx: FloatArray
    cy: FloatArray
    radius: FloatArray
    goal: FloatArray
    start: FloatArray


def padded_blocks(n: int) -> FloatArray:
    """``(n, BLOCK + PAD)`` for ``n`` blocks of uniforms (to be drawn into ``[:, :BLOCK]``), padded."""
    return np.full((n, BLOCK + PAD), 0.5)


def vectorizable(spec: RandomScenes, max_active: int | None) -> bool:
    """Whether :func:`sample_layouts` follows ``sample_layout`` for ``spec``: the plain gap test of small
    scenes (no disc grid, no zone-overlap rule, no disjoint zones)."""
    small = spec.num_obstacles <= GRID_MIN and (max_active is None or spec.num_obstacles <= max_active)
    return small and not spec.disjoint_zones


def sample_layouts(
    u: FloatArray, spec: RandomScenes, fast: ModuleType | None = None
) -> tuple[Layouts, NDArray[np.bool_]]:
    """The scenes ``sample_layout`` draws from the blocks ``u`` ``(n, BLOCK)`` (one block each), and ``ok``
    ``(n,)``: False where the scene needs more than its block (its arrays are then meaningless).

    ``u`` may also be ``(n, BLOCK + PAD)``, each block followed by padding (what :func:`padded_blocks` gives).
    ``spec`` must be :func:`vectorizable`. ``fast``: :mod:`~rantzer_envs.envs.nav.fast_kernels` to sample
    block by block in compiled code (the same scenes; a few more blocks may be left to ``sample_layout``).
    """
    n = u.shape[0]
    m = spec.num_obstacles
    width = BLOCK + PAD
    if u.shape[1] == width and u.flags.c_contiguous:
        blocks = u
    else:
        blocks = padded_blocks(n)
        blocks[:, :BLOCK] = u
    flat = blocks.ravel()
    cx, cy, rad = np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, m))
    ptr = np.zeros(n, dtype=np.int64)  # next unread uniform of each block
    placed = np.zeros(n, dtype=np.int64)
    ok = np.ones(n, dtype=bool)
    goal, start = np.zeros((n, 2)), np.zeros((n, 2))
    if fast is not None:
        (x0, y0), (x1, y1) = spec.arena
        fast.sample_blocks(
            flat,
            width,
            BLOCK,
            m,
            np.array([x0, y0, x1, y1], dtype=np.float64),
            np.array(spec.radius_range, dtype=np.float64),
            np.array(spec.narrow_gap_range, dtype=np.float64),
            float(spec.narrow_gap_prob),
            MIN_GAP,
            WALL_MARGIN + spec.robot_radius,
            float(spec.robot_radius),
            float(spec.repulsion.d),
            float(spec.min_start_goal),
            cx,
            cy,
            rad,
            goal,
            start,
            ok,
        )
        return Layouts(cx, cy, rad, goal, start), ok
    _place_obstacles(flat, width, spec, cx, cy, rad, ptr, placed, ok)
    _place_ends(flat, width, spec, cx, cy, rad, ptr, ok, goal, start)
    return Layouts(cx, cy, rad, goal, start), ok


def _place_obstacles(
    flat: FloatArray,
    width: int,
    spec: RandomScenes,
    cx: FloatArray,
    cy: FloatArray,
    rad: FloatArray,
    ptr: NDArray[np.int64],
    placed: NDArray[np.int64],
    ok: NDArray[np.bool_],
) -> None:
    """The obstacle loop of ``sample_layout``: one try of every unfinished block per round."""
    m = spec.num_obstacles
    (x0, y0), (x1, y1) = spec.arena
    r0, r1 = spec.radius_range
    g0, g1 = spec.narrow_gap_range
    narrow = spec.narrow_gap_prob
    slots = np.arange(m)
    act = np.arange(ptr.size) if m else np.zeros(0, dtype=np.int64)
    while act.size:
        at = act * width + ptr[act]
        k = placed[act]
        r = r0 + (r1 - r0) * flat[at]
        has = k > 0  # the narrow-pair uniform is drawn only once a disc exists
        pair = has & (flat[at + 1] < narrow)
        nxt = at + 1 + has
        px = x0 + r + (x1 - x0 - 2 * r) * flat[nxt]
        py = y0 + r + (y1 - y0 - 2 * r) * flat[nxt + 1]
        used = 3 + has + pair
        near = np.flatnonzero(pair)
        if near.size:  # next to disc `base` at a narrow gap, in direction `angle`
            rows, kn, un = act[near], k[near], nxt[near]
            base = np.minimum((flat[un] * kn).astype(np.int64), kn - 1)
            angles = (_TWO_PI * flat[un + 1]).tolist()
            dist = rad[rows, base] + r[near] + g0 + (g1 - g0) * flat[un + 2]
            cos = np.fromiter(map(math.cos, angles), np.float64, len(angles))
            sin = np.fromiter(map(math.sin, angles), np.float64, len(angles))
            px[near] = cx[rows, base] + dist * cos
            py[near] = cy[rows, base] + dist * sin
        out = (px - r < x0) | (px + r > x1) | (py - r < y0) | (py + r > y1)
        w = int(k.max())  # the discs placed so far (in slots below w)
        ex = px[:, None] - cx[act, :w]
        ey = py[:, None] - cy[act, :w]
        reach = r[:, None] + rad[act, :w] + MIN_GAP
        hit = (ex * ex + ey * ey <= reach * reach) & (slots[:w] < k[:, None])
        good = ~(out | hit.any(axis=1))
        ptr[act] += used
        g = np.flatnonzero(good)
        rows, slot = act[g], k[g]
        cx[rows, slot], cy[rows, slot], rad[rows, slot] = px[g], py[g], r[g]
        placed[rows] += 1
        # a try never reaches the sampler's 200 per disc inside one block (each reads at least 3 uniforms)
        ok[act[ptr[act] > BLOCK]] = False
        act = act[ok[act] & (placed[act] < m)]


def _place_ends(
    flat: FloatArray,
    width: int,
    spec: RandomScenes,
    cx: FloatArray,
    cy: FloatArray,
    rad: FloatArray,
    ptr: NDArray[np.int64],
    ok: NDArray[np.bool_],
    goal: FloatArray,
    start: FloatArray,
) -> None:
    """Goal and start of ``sample_layout``: the first free point, then the first later free point at least
    ``min_start_goal`` from it (inside one block no ``free_point`` call reaches its 500 tries)."""
    (x0, y0), (x1, y1) = spec.arena
    rr = spec.robot_radius
    margin = WALL_MARGIN + rr
    # free_point's arithmetic, on the same floats
    bx, by = x0 + margin, y0 + margin
    wx, wy = x1 - x0 - 2 * margin, y1 - y0 - 2 * margin
    d = spec.repulsion.d
    far = spec.min_start_goal
    todo = np.flatnonzero(ok)
    got_goal = np.zeros(ptr.size, dtype=bool)
    goal_t = np.zeros(ptr.size, dtype=np.int64)
    for lo, hi in itertools.pairwise(POINT_ROUNDS):
        if todo.size == 0:
            break
        t = np.arange(lo, hi)
        first = ptr[todo, None] + 2 * t  # (rows, T): the x uniform of point t
        valid = first + 2 <= BLOCK
        at = todo[:, None] * width + np.minimum(first, BLOCK)
        px = bx + wx * flat[at]
        py = by + wy * flat[at + 1]
        ro = rad[todo] + rr
        ex = px[:, :, None] - cx[todo, None, :]
        ey = py[:, :, None] - cy[todo, None, :]
        blocked = ex * ex + ey * ey - (ro * ro)[:, None, :] < d
        free = valid & ~blocked.any(axis=2)
        new = np.flatnonzero(~got_goal[todo] & free.any(axis=1))
        if new.size:
            j = np.argmax(free[new], axis=1)
            rows = todo[new]
            goal[rows, 0], goal[rows, 1] = px[new, j], py[new, j]
            goal_t[rows] = lo + j
            got_goal[rows] = True
        have = np.flatnonzero(got_goal[todo])
        rows = todo[have]
        dx = px[have] - goal[rows, 0:1]
        dy = py[have] - goal[rows, 1:2]
        h = np.sqrt(dx * dx + dy * dy)
        cand = free[have] & (t > goal_t[rows, None])
        # hypot and sqrt(dx^2 + dy^2) may differ in the last bit: decide the close ones with math.hypot
        unsure = np.argwhere(cand & (np.abs(h - far) <= 1e-12 * (1.0 + far)))
        ok_far = h >= far
        for a, b in unsure.tolist():
            ok_far[a, b] = math.hypot(float(dx[a, b]), float(dy[a, b])) >= far
        cand &= ok_far
        hit = np.flatnonzero(cand.any(axis=1))
        if hit.size:
            j = np.argmax(cand[hit], axis=1)
            start[rows[hit], 0], start[rows[hit], 1] = px[have[hit], j], py[have[hit], j]
        done = np.zeros(todo.size, dtype=bool)
        done[have[hit]] = True
        todo = todo[~done]
    ok[todo] = False


def _counting_stream(first: list[float], rng: np.random.Generator, drawn: list[int]) -> Iterator[float]:
    """The uniforms ``first`` then further blocks of ``rng`` (counted in ``drawn[0]``)."""

    def block(_: None) -> list[float]:
        drawn[0] += BLOCK
        values: list[float] = rng.random(BLOCK).tolist()
        return values

    return itertools.chain(first, itertools.chain.from_iterable(map(block, itertools.repeat(None))))


class LayoutStock(PicklesFast):
    """The next random scenes of each of ``num_rows`` rows (a :class:`~rantzer_envs.envs.nav.row_stock.RowStock`
    of :func:`sample_layouts` passes).

    Parameters
    ----------
    spec, max_active
        As :func:`~rantzer_envs.envs.nav.sampler.sample_layout`. Specs that are not :func:`vectorizable` are
        drawn row by row when needed (nothing is stocked).
    batch
        As :class:`~rantzer_envs.envs.nav.row_stock.RowStock`.
    fast
        As :func:`sample_layouts`.
    """

    def __init__(
        self,
        spec: RandomScenes,
        max_active: int | None,
        num_rows: int,
        batch: int | None = None,
        fast: ModuleType | None = None,
    ) -> None:
        self.spec = spec
        self.fast = fast
        self.max_active = max_active
        m = spec.num_obstacles
        self._stock = (
            RowStock(num_rows, [(m,), (m,), (m,), (2,), (2,)], self._draw, self._one_by_one, batch, fast)
            if vectorizable(spec, max_active)
            else None
        )

    def take(self, rows: NDArray[np.intp], rng_of: Callable[[int], np.random.Generator]) -> Layouts:
        """The scenes of the episodes ``rows`` (distinct) start now, in order."""
        if self._stock is None:
            return Layouts(*self._one_by_one([rng_of(i) for i in rows.tolist()]))
        return Layouts(*self._stock.take(rows, rng_of))

    def forget(self, rows: list[int]) -> None:
        """Drop the stocked scenes of ``rows`` (their generators were replaced)."""
        if self._stock is not None:
            self._stock.forget(rows)

    def give_back(self, rngs: list[np.random.Generator | None]) -> None:
        """Rewind each generator to before its stocked scenes and drop them (the rows leave random scenes)."""
        if self._stock is not None:
            self._stock.give_back(rngs)

    def _one_by_one(self, rngs: list[np.random.Generator]) -> tuple[FloatArray, ...]:
        return _stack([sample_layout(rng, self.spec, self.max_active) for rng in rngs])

    def _draw(self, rngs: list[np.random.Generator]) -> tuple[tuple[FloatArray, ...], NDArray[np.int64]]:
        """The next scene of each generator in one pass, and the uniforms each took."""
        u = padded_blocks(len(rngs))
        for j, rng in enumerate(rngs):
            rng.random(out=u[j, :BLOCK])
        lay, ok = sample_layouts(u, self.spec, self.fast)
        drawn = np.full(len(rngs), BLOCK, dtype=np.int64)
        for j in np.flatnonzero(~ok).tolist():  # past its block: sample_layout finishes it from that block on
            count = [BLOCK]
            stream = _counting_stream(u[j, :BLOCK].tolist(), rngs[j], count)
            one = _stack([sample_layout(rngs[j], self.spec, self.max_active, stream.__next__)])
            for whole, part in zip(lay, one):
                whole[j] = part[0]
            drawn[j] = count[0]
        return tuple(lay), drawn


def _stack(layouts: list[Layout]) -> Layouts:
    """:class:`Layouts` of sampled :class:`~rantzer_envs.envs.nav.sampler.Layout` s."""
    n = len(layouts)
    centers = np.array([lay.centers for lay in layouts], dtype=np.float64).reshape(n, -1, 2)
    radii = np.array([lay.radii for lay in layouts], dtype=np.float64).reshape(n, -1)
    ends = np.array([(lay.goal, lay.start) for lay in layouts], dtype=np.float64).reshape(n, 2, 2)
    return Layouts(centers[:, :, 0], centers[:, :, 1], radii, ends[:, 0], ends[:, 1])
