"""The one sampler of random navigation episodes: scenes (discs, goal, start) and free starts, in numpy.

Every engine plays the episodes drawn here: the single env and each row of the batched env draw from their
own generator (a row's draws depend on that generator only, never on the other rows), the ``random_scene``
preset and the bench draw through the same functions. :func:`draw_scenes` draws many scenes at once;
:func:`draw_free_points` draws starts (and goals) outside every repulsion zone.

**The distribution.** A scene is ``M`` discs placed by rejection sampling from a stream of *tries*: a try
draws a radius uniform in ``radius_range`` and, with probability ``narrow_gap_prob`` once a disc exists, a
*narrow pair*: a position at a surface gap uniform in ``narrow_gap_range`` from a disc placed earlier (chosen
uniformly), in a uniform direction; otherwise a uniform position in the arena. A try is kept when the disc
lies in the arena and keeps a surface gap above :data:`MIN_GAP` from every kept disc (with ``disjoint_zones``:
its repulsion zone is disjoint from theirs, and no narrow pairs). With ``max_active`` (the v1 table's ``K``)
a disc whose zone would overlap ``max_active`` others, or raise a neighbour's overlaps to that many, is
rejected too: no point then lies in more than ``max_active`` zones. The goal is the first uniform point of
the arena shrunk by :data:`WALL_MARGIN` plus the robot radius that lies outside every zone (``beta >= d``),
the start the next such point at least ``min_start_goal`` from the goal.

**Rounds.** The tries are taken in rounds, to be vectorised: with ``k`` discs kept, the next round is
``max(1, k // ROUND_DIVISOR)`` tries, whose narrow pairs lean on the ``k`` discs kept before the round and
which are then kept greedily in order (a try meeting a disc kept earlier in its round is dropped). Up to
:data:`ROUND_DIVISOR` discs the rounds are single tries: the default 8-obstacle scenes are exactly the
one-by-one process. A try reads :data:`UNIFORMS_PER_TRY` uniforms, a scene of ``M`` discs a budget of
:func:`try_budget` tries; a scene that does not fit in its budget is drawn again with twice as many.

:func:`place_discs` is the numpy reference of the rounds; :mod:`rantzer_envs.scenes.sampling_kernels` is its
compiled twin (the same discs, bit for bit: ``tests/scenes/test_sampling.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes.model import NavScene, Obstacle, Point

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Goal and start keep this distance (plus the robot radius) from the arena walls.
WALL_MARGIN = 0.25
#: Minimum surface gap of discs not placed as a narrow pair.
MIN_GAP = 0.01
#: Uniforms a try reads: radius, narrow-pair test, then x, y (free) or base, direction, gap (narrow pair).
UNIFORMS_PER_TRY = 5
#: A round holds ``max(1, k // ROUND_DIVISOR)`` tries when ``k`` discs are kept.
ROUND_DIVISOR = 4
#: Points drawn per round of a goal or start search (2 uniforms each; most find one in the first round).
POINTS = 128
#: Rounds of :data:`POINTS` points before a scene is drawn again (or a start search fails).
POINT_ROUNDS = 200
#: Whole-scene draws before a ``ValueError`` (the request is too dense).
ATTEMPTS = 12
#: Discs above which a fixed scene's free-point test (:class:`FreeSpace`) reads a grid of the zones.
GRID_MIN = 64
#: Points of a round tested at a time (the first few are usually free).
FIRST = 8
#: Relative growth of a grid cell over the largest interaction distance (absorbs rounding).
CELL_SLACK = 1e-6
_TWO_PI = 2.0 * math.pi


class SceneSpec(Protocol):
    """What a random scene is drawn from (``RandomScenes`` of the env; the ``random_scene`` preset's arguments)."""

    @property
    def num_obstacles(self) -> int: ...
    @property
    def radius_range(self) -> tuple[float, float]: ...
    @property
    def narrow_gap_prob(self) -> float: ...
    @property
    def narrow_gap_range(self) -> tuple[float, float]: ...
    @property
    def disjoint_zones(self) -> bool: ...
    @property
    def min_start_goal(self) -> float: ...
    @property
    def robot_radius(self) -> float: ...
    @property
    def repulsion(self) -> RepulsiveProfile: ...
    @property
    def arena(self) -> tuple[Point, Point]: ...


class SceneDraws(NamedTuple):
    """``n`` drawn scenes: disc centres ``cx, cy`` and radii (not inflated) ``(n, M)``, goal and start ``(n, 2)``."""

    cx: FloatArray
    cy: FloatArray
    radius: FloatArray
    goal: FloatArray
    start: FloatArray

    def scene(self, i: int, spec: SceneSpec, name: str = "random") -> NavScene:
        """The validated :class:`NavScene` of scene ``i`` (with its start)."""
        obstacles = tuple(
            Obstacle(center=(x, y), radius=r)
            for x, y, r in zip(self.cx[i].tolist(), self.cy[i].tolist(), self.radius[i].tolist())
        )
        g, s = self.goal[i].tolist(), self.start[i].tolist()
        return NavScene(
            goal=(g[0], g[1]),
            start=(s[0], s[1]),
            repulsion=spec.repulsion,
            obstacles=obstacles,
            robot_radius=spec.robot_radius,
            arena=spec.arena,
            name=name,
        )


def scene_draws(scenes: Sequence[NavScene]) -> SceneDraws:
    """The :class:`SceneDraws` of given scenes (each with a start and the same number of discs): what
    :meth:`SceneDraws.scene` turns back into them."""
    n = len(scenes)
    m = len(scenes[0].obstacles) if n else 0
    centers = np.array([s.centers for s in scenes], dtype=np.float64).reshape(n, m, 2)
    radii = np.array([s.radii for s in scenes], dtype=np.float64).reshape(n, m)
    ends = np.array([(s.goal, s.start) for s in scenes], dtype=np.float64).reshape(n, 2, 2)
    return SceneDraws(centers[:, :, 0], centers[:, :, 1], radii, ends[:, 0], ends[:, 1])


#: ``place(u, spec, m, rule) -> (cx, cy, radius, kept)``: :func:`place_discs` or its compiled twin.
Placer = Callable[[FloatArray, SceneSpec, int, "PlacementRule"], tuple[FloatArray, FloatArray, FloatArray, IntArray]]
#: ``search(first, cx, cy, r2, d, far, box) -> (ends, has_goal, found)``: the first round of the goal and start
#: search, compiled (:mod:`rantzer_envs.scenes.sampling_kernels`); None: the numpy round.
EndSearch = Callable[
    [FloatArray, FloatArray, FloatArray, FloatArray, float, float, tuple[float, float, float, float]],
    tuple[FloatArray, BoolArray, BoolArray],
]


class Tries(NamedTuple):
    """The tries of ``n`` scenes, ``(n, T)`` each: radius, narrow-pair flag, free position, base uniform,
    direction (cosine, sine) and surface gap of a narrow pair; ``zone`` the zone radius ``sqrt(d + (r+rho)^2)``."""

    r: FloatArray
    narrow: BoolArray
    fx: FloatArray
    fy: FloatArray
    base: FloatArray
    cos: FloatArray
    sin: FloatArray
    gap: FloatArray
    zone: FloatArray


class PlacementRule(NamedTuple):
    """The acceptance rule of a try: ``arena`` ``(x0, y0, x1, y1)``; ``disjoint``: zones must be disjoint (else
    a surface gap above :data:`MIN_GAP`); ``limit``: the most other zones a zone may overlap (-1: no limit)."""

    arena: tuple[float, float, float, float]
    disjoint: bool
    limit: int
    cell: float


def try_budget(m: int, attempt: int = 0) -> int:
    """Tries of a scene of ``m`` discs at its ``attempt``-th draw (doubling at each new draw)."""
    return (2 * m + 32) << attempt


def make_tries(u: FloatArray, spec: SceneSpec) -> Tries:
    """The tries of the uniforms ``u`` ``(n, T, UNIFORMS_PER_TRY)`` (elementwise, so a row depends on its own
    uniforms only; the direction's cosine and sine by Python's ``math``, the same floats on every machine)."""
    (x0, y0), (x1, y1) = spec.arena
    r0, r1 = spec.radius_range
    g0, g1 = spec.narrow_gap_range
    rho = spec.robot_radius
    r = r0 + (r1 - r0) * u[..., 0]
    narrow = (u[..., 1] < spec.narrow_gap_prob) & (not spec.disjoint_zones)
    fx = x0 + r + (x1 - x0 - 2.0 * r) * u[..., 2]
    fy = y0 + r + (y1 - y0 - 2.0 * r) * u[..., 3]
    cos = np.zeros(r.shape)
    sin = np.zeros(r.shape)
    at = np.nonzero(narrow)
    angles = (_TWO_PI * u[..., 3][at]).tolist()
    cos[at] = np.fromiter(map(math.cos, angles), np.float64, len(angles))
    sin[at] = np.fromiter(map(math.sin, angles), np.float64, len(angles))
    gap = g0 + (g1 - g0) * u[..., 4]
    inflated = r + rho
    zone = np.sqrt(spec.repulsion.d + inflated * inflated)
    return Tries(r, narrow, fx, fy, u[..., 2], cos, sin, gap, zone)


def placement_rule(spec: SceneSpec, max_active: int | None) -> PlacementRule:
    """The :class:`PlacementRule` of ``spec`` (the zone-overlap limit binds only beyond ``max_active`` discs)."""
    (x0, y0), (x1, y1) = spec.arena
    limit = -1 if max_active is None or spec.num_obstacles <= max_active else max_active - 1
    rho = spec.robot_radius
    zone = math.sqrt(spec.repulsion.d + (spec.radius_range[1] + rho) ** 2)
    reach = 2.0 * zone if spec.disjoint_zones or limit >= 0 else 2.0 * spec.radius_range[1] + MIN_GAP
    return PlacementRule((x0, y0, x1, y1), spec.disjoint_zones, limit, reach * (1.0 + CELL_SLACK) + 1e-12)


def _round_tries(tries: Tries, rows: IntArray, at: IntArray) -> Tries:
    return Tries._make(f[rows[:, None], at] for f in tries)


def place_discs(
    u: FloatArray, spec: SceneSpec, m: int, rule: PlacementRule
) -> tuple[FloatArray, FloatArray, FloatArray, IntArray]:
    """The discs the rounds of the module docstring keep from the tries of the uniforms ``u``
    ``(n, T, UNIFORMS_PER_TRY)`` (:func:`make_tries`): ``cx, cy, radius`` ``(n, m)`` and the count kept
    ``(n,)`` (``< m``: the budget ran out; those rows are meaningless).

    The numpy reference: each round tests its tries of every unfinished row against all kept discs.
    """
    tries = make_tries(u, spec)
    n, t_max = tries.r.shape
    cx, cy, rad, zone = np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, m))
    degree = np.zeros((n, m), dtype=np.int64)
    kept = np.zeros(n, dtype=np.int64)
    nxt = np.zeros(n, dtype=np.int64)  # the next unread try of each row
    x0, y0, x1, y1 = rule.arena
    limit = rule.limit
    act = np.flatnonzero(kept < m) if t_max else np.zeros(0, dtype=np.int64)
    while act.size:
        k0 = kept[act]
        size = np.minimum(np.maximum(1, k0 // ROUND_DIVISOR), t_max - nxt[act])
        width = int(size.max())
        lane = np.arange(width)
        live = lane < size[:, None]  # (a, R)
        at = np.minimum(nxt[act, None] + lane, t_max - 1)
        c = _round_tries(tries, act, at)
        rows = act[:, None]
        pair = c.narrow & (k0 > 0)[:, None]
        base = np.minimum((c.base * k0[:, None]).astype(np.int64), np.maximum(k0 - 1, 0)[:, None])
        dist = (rad[rows, base] + c.r) + c.gap
        px = np.where(pair, cx[rows, base] + dist * c.cos, c.fx)
        py = np.where(pair, cy[rows, base] + dist * c.sin, c.fy)
        ok = live & ~((px - c.r < x0) | (px + c.r > x1) | (py - c.r < y0) | (py + c.r > y1))
        w = int(k0.max())
        if w:
            placed = np.arange(w) < k0[:, None]  # (a, w)
            ex = px[:, :, None] - cx[act, None, :w]
            ey = py[:, :, None] - cy[act, None, :w]
            d2 = ex * ex + ey * ey
            zr = c.zone[:, :, None] + zone[act, None, :w]
            reach = zr if rule.disjoint else (c.r[:, :, None] + rad[act, None, :w]) + MIN_GAP
            ok &= ~((d2 <= reach * reach) & placed[:, None, :]).any(axis=2)
            if limit >= 0:
                touch = (d2 < zr * zr) & placed[:, None, :] & ok[:, :, None]  # (a, R, w)
                ok &= touch.sum(axis=2) <= limit
                # a try counts the tries before it in its round that may also be kept and touch the same disc
                pre = touch & ok[:, :, None]
                earlier = np.cumsum(pre, axis=1) - pre
                ok &= ~(touch & (degree[act, None, :w] + earlier >= limit)).any(axis=2)
        keep = _greedy(px, py, c, ok, rule)
        keep &= np.cumsum(keep, axis=1) <= (m - k0)[:, None]
        ra, la = np.nonzero(keep)
        slot = k0[ra] + np.cumsum(keep, axis=1)[ra, la] - 1
        row = act[ra]
        cx[row, slot], cy[row, slot] = px[ra, la], py[ra, la]
        rad[row, slot], zone[row, slot] = c.r[ra, la], c.zone[ra, la]
        if limit >= 0 and w:
            hit = touch[ra, la]  # (kept, w): the earlier discs each kept try touches
            degree[row, slot] = hit.sum(axis=1)
            np.add.at(degree, (np.repeat(row, w), np.tile(np.arange(w), row.size)), hit.ravel().astype(np.int64))
        kept[act] += keep.sum(axis=1)
        nxt[act] += size
        act = act[(kept[act] < m) & (nxt[act] < t_max)]
    return cx, cy, rad, kept


def _greedy(px: FloatArray, py: FloatArray, c: Tries, ok: BoolArray, rule: PlacementRule) -> BoolArray:
    """Which of the acceptable tries ``ok`` ``(a, R)`` of a round are kept: in order, each unless it meets a try
    kept before it in the round (too close, or with a zone limit overlapping zones)."""
    width = ok.shape[1]
    if width == 1:
        return ok.copy()
    ex = px[:, :, None] - px[:, None, :]
    ey = py[:, :, None] - py[:, None, :]
    d2 = ex * ex + ey * ey
    zr = c.zone[:, :, None] + c.zone[:, None, :]
    reach = zr if rule.disjoint else (c.r[:, :, None] + c.r[:, None, :]) + MIN_GAP
    meet = d2 <= reach * reach
    if rule.limit >= 0:
        meet |= d2 < zr * zr
    lane = np.arange(width)
    meet &= (lane[None, :, None] > lane[None, None, :]) & ok[:, None, :] & ok[:, :, None]  # (a, later, earlier)
    row, later, earlier = np.nonzero(meet)
    keep = ok.copy()
    keep[row, later] = False  # kept at once: the tries without an earlier rival
    open_ = ok & ~keep
    while open_.any():  # the earliest undecided try is decided at each pass
        rej = np.zeros_like(ok)
        hit = keep[row, earlier]
        rej[row[hit], later[hit]] = True
        rej &= open_
        still = open_ & ~rej
        pending = np.zeros_like(ok)
        wait = still[row, earlier]
        pending[row[wait], later[wait]] = True
        now = still & ~pending
        keep |= now
        open_ &= ~(rej | now)
    return keep


def draw_scenes(
    rngs: Sequence[np.random.Generator],
    spec: SceneSpec,
    max_active: int | None = None,
    place: Placer | None = None,
    attempts: int = ATTEMPTS,
    search: EndSearch | None = None,
) -> SceneDraws:
    """One random scene per generator (module docstring), ``(len(rngs), M)``.

    Scene ``i`` reads ``rngs[i]`` only: one block of :func:`try_budget` tries followed by the first
    :data:`POINTS` points for the goal and start, then more points if needed (a scene that does not fit its
    tries draws a new, larger block).
    ``place``: :func:`place_discs` (default) or its compiled twin (``place_discs_compiled``), the same scenes.
    ``attempts``: draws of a scene before a ``ValueError``. ``search``: the compiled first round of the goal
    and start search (``first_ends_compiled``), the same points.
    """
    place = place_discs if place is None else place
    n, m = len(rngs), spec.num_obstacles
    rule = placement_rule(spec, max_active)
    out = SceneDraws(np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, 2)), np.zeros((n, 2)))
    todo = np.arange(n)
    box = shrunk_box(spec.arena, WALL_MARGIN + spec.robot_radius)
    for attempt in range(attempts):
        if todo.size == 0:
            return out
        t = try_budget(m, attempt) if m else 0
        width = t * UNIFORMS_PER_TRY
        u = np.empty((todo.size, width + 2 * POINTS))
        for j, i in enumerate(todo.tolist()):
            rngs[i].random(out=u[j])  # one call per row: its tries and its first points
        cx, cy, rad, kept = place(u[:, :width].reshape(todo.size, t, UNIFORMS_PER_TRY), spec, m, rule)
        full = np.flatnonzero(kept == m)
        r2 = rad[full] + spec.robot_radius
        r2 *= r2
        rows_rngs = [rngs[j] for j in todo[full].tolist()]
        ends, found = _goal_and_start(rows_rngs, u[full, width:], cx[full], cy[full], r2, spec, box, search)
        done = full[found]
        rows = todo[done]
        out.cx[rows], out.cy[rows], out.radius[rows] = cx[done], cy[done], rad[done]
        out.goal[rows], out.start[rows] = ends[found, 0], ends[found, 1]
        left = np.ones(todo.size, dtype=bool)
        left[done] = False
        todo = todo[left]
    if todo.size:
        raise ValueError(
            f"num_obstacles={m}: could not place that many obstacles (with goal and start clear of every zone) "
            f"in arena={spec.arena} in {attempts} draws"
        )
    return out


def _goal_and_start(
    rngs: list[np.random.Generator],
    first: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    r2: FloatArray,
    spec: SceneSpec,
    box: tuple[float, float, float, float],
    search: EndSearch | None = None,
) -> tuple[FloatArray, BoolArray]:
    """Goal and start of each scene ``(n, M)`` (squared inflated radii ``r2``): rounds of :data:`POINTS` uniform
    points of ``box``, the first round from ``first`` ``(n, 2 POINTS)``, the next ones from the scene's own
    generator; the goal is the first outside every zone, the start the next at
    least ``min_start_goal`` from it. Returns ``(n, 2, 2)`` and which scenes found both in
    :data:`POINT_ROUNDS` rounds. ``search``: the first round compiled (the same points)."""
    n = len(rngs)
    x0, y0, wx, wy = box
    d, far = spec.repulsion.d, spec.min_start_goal
    u = np.array(first)
    if search is None:
        ends = np.zeros((n, 2, 2))
        has_goal = np.zeros(n, dtype=bool)
        found = np.zeros(n, dtype=bool)
        todo = np.arange(n)
        k0 = 0
    else:
        ends, has_goal, found = search(u, cx, cy, r2, d, far, box)
        todo = np.flatnonzero(~found)
        k0 = 1
    lane = np.arange(POINTS)
    m = cx.shape[1]
    # small scenes test every point at once; large ones the first few points first (they usually hold both)
    chunks = ((0, POINTS),) if m * POINTS <= 8192 else ((0, FIRST), (FIRST, 4 * FIRST), (4 * FIRST, POINTS))
    for k in range(k0, POINT_ROUNDS):
        if todo.size == 0:
            break
        for j in todo.tolist() if k else ():
            rngs[j].random(out=u[j])
        px = x0 + wx * u[todo, 0::2]  # (a, P)
        py = y0 + wy * u[todo, 1::2]
        free = np.zeros(px.shape, dtype=bool)
        goal_at = np.full(todo.size, -1)
        hit = np.zeros(todo.size, dtype=bool)
        for lo, hi in chunks:
            p = np.flatnonzero(~hit)
            if p.size == 0:
                break
            rows = todo[p]
            ex = px[p, lo:hi, None] - cx[rows, None, :]
            ey = py[p, lo:hi, None] - cy[rows, None, :]
            free[p, lo:hi] = ~(ex * ex + ey * ey - r2[rows, None, :] < d).any(axis=2)
            new = p[(goal_at[p] < 0) & ~has_goal[rows] & free[p, :hi].any(axis=1)]
            goal_at[new] = np.argmax(free[new, :hi], axis=1)
            g = todo[new]
            ends[g, 0, 0], ends[g, 0, 1] = px[new, goal_at[new]], py[new, goal_at[new]]
            has_goal[g] = True
            dx = px[p, :hi] - ends[rows, 0, 0][:, None]
            dy = py[p, :hi] - ends[rows, 0, 1][:, None]
            ok = free[p, :hi] & (lane[:hi] > goal_at[p, None]) & (dx * dx + dy * dy >= far * far)
            ok &= has_goal[rows, None]
            got = ok.any(axis=1)
            j = np.argmax(ok, axis=1)
            s = p[got]
            ends[todo[s], 1, 0], ends[todo[s], 1, 1] = px[s, j[got]], py[s, j[got]]
            hit[s] = True
        found[todo[hit]] = True
        todo = todo[~hit]
    return ends, found


class FreeSpace:
    """The points of ``box`` (:func:`shrunk_box`) outside every repulsion zone of the discs ``centers``
    ``(M, 2)``, ``inflated`` ``(M,)`` (``beta = |p - c|^2 - R^2 >= d``), drawn uniformly :data:`POINTS` at a time.

    Above :data:`GRID_MIN` discs a point is tested against the discs of a grid of the zones (those whose zone
    may hold it), else against every disc: the same decision either way.
    """

    def __init__(
        self, centers: FloatArray, inflated: FloatArray, d: float, box: tuple[float, float, float, float]
    ) -> None:
        self.d = float(d)
        self.x0, self.y0, self.wx, self.wy = box
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
        r2 = np.asarray(inflated, dtype=np.float64).reshape(-1) ** 2
        self._table: FloatArray | None = None
        if r2.size > GRID_MIN:
            zone = np.sqrt(self.d + r2)
            self.cell = float(np.max(zone)) * (1.0 + CELL_SLACK) + 1e-12
            self.origin = c.min(axis=0)
            ij = np.floor((c - self.origin) / self.cell).astype(np.int64)
            self.nx, self.ny = int(ij[:, 0].max()) + 3, int(ij[:, 1].max()) + 3
            # each disc is filed in the 3 x 3 cells around its own: a point's cell lists every zone that may hold it
            ids = np.repeat(np.arange(r2.size), 9)
            di = np.tile(np.repeat(np.arange(-1, 2), 3), r2.size)
            dj = np.tile(np.tile(np.arange(-1, 2), 3), r2.size)
            key = (ij[ids, 0] + 1 + di) * self.ny + (ij[ids, 1] + 1 + dj)
            order = np.argsort(key, kind="stable")
            key, ids = key[order], ids[order]
            first = np.searchsorted(key, key, side="left")
            rank = np.arange(key.size) - first
            width = int(rank.max()) + 1
            table = np.zeros((self.nx * self.ny + 1, 3, width))
            table[:, 0, :] = table[:, 1, :] = np.inf  # padding: a disc infinitely far away
            table[key, 0, rank], table[key, 1, rank], table[key, 2, rank] = c[ids, 0], c[ids, 1], r2[ids]
            self._table = table
        self._cx, self._cy, self._r2 = c[:, 0].copy(), c[:, 1].copy(), r2

    def free(self, px: FloatArray, py: FloatArray) -> BoolArray:
        """Whether each point ``(px, py)`` ``(N,)`` lies outside every zone."""
        if self._table is None:
            ex = px[:, None] - self._cx
            ey = py[:, None] - self._cy
            r2 = self._r2
        else:
            fx = np.floor((px - self.origin[0]) / self.cell) + 1
            fy = np.floor((py - self.origin[1]) / self.cell) + 1
            inside = (fx >= 0) & (fx < self.nx) & (fy >= 0) & (fy < self.ny)
            cell = np.where(inside, fx * self.ny + fy, self.nx * self.ny).astype(np.int64)
            near = self._table[cell]  # (N, 3, C)
            ex = px[:, None] - near[:, 0]
            ey = py[:, None] - near[:, 1]
            r2 = near[:, 2]
        blocked = np.asarray((ex * ex + ey * ey - r2 < self.d).any(axis=1), dtype=bool)
        return ~blocked


#: ``first(space, px, py) -> index``: the first free point of each row ``(n, P)`` (-1: none), compiled.
FreeSearch = Callable[["FreeSpace", FloatArray, FloatArray], IntArray]


def draw_free_points(
    rngs: Sequence[np.random.Generator], space: FreeSpace, what: str, search: FreeSearch | None = None
) -> FloatArray:
    """One free point of ``space`` per generator, ``(len(rngs), 2)``: the first free one of rounds of
    :data:`POINTS` uniform points of the box read from that generator (one call per round), every row's round
    tested at once, the first :data:`FIRST` points first. A ``ValueError`` naming ``what`` when
    :data:`POINT_ROUNDS` rounds find none. ``search``: the test compiled (``first_free_compiled``), the same
    points."""
    out = np.empty((len(rngs), 2))
    todo = np.arange(len(rngs))
    chunks = ((0, FIRST), (FIRST, 4 * FIRST), (4 * FIRST, POINTS))
    for _ in range(POINT_ROUNDS):
        if todo.size == 0:
            return out
        u = np.empty((todo.size, 2 * POINTS))
        for j, i in enumerate(todo.tolist()):
            rngs[i].random(out=u[j])
        px = space.x0 + space.wx * u[:, 0::2]
        py = space.y0 + space.wy * u[:, 1::2]
        hit = np.zeros(todo.size, dtype=bool)
        if search is not None:
            first = search(space, px, py)
            s = np.flatnonzero(first >= 0)
            at = first[s]
            out[todo[s], 0], out[todo[s], 1] = px[s, at], py[s, at]
            hit[s] = True
        for lo, hi in chunks if search is None else ():
            p = np.flatnonzero(~hit)
            if p.size == 0:
                break
            free = space.free(px[p, lo:hi].ravel(), py[p, lo:hi].ravel()).reshape(p.size, hi - lo)
            got = free.any(axis=1)
            at = lo + np.argmax(free, axis=1)[got]
            s = p[got]
            out[todo[s], 0], out[todo[s], 1] = px[s, at], py[s, at]
            hit[s] = True
        todo = todo[~hit]
    if todo.size:
        box = ((space.x0, space.y0), (space.x0 + space.wx, space.y0 + space.wy))
        raise ValueError(f"{what}: no start outside the repulsion zones could be drawn in the box {box}")
    return out


def scene_free_space(scene: NavScene, arena: tuple[Point, Point]) -> FreeSpace:
    """The :class:`FreeSpace` of ``scene`` in ``arena`` shrunk by :data:`WALL_MARGIN` plus the robot radius."""
    box = shrunk_box(arena, WALL_MARGIN + scene.robot_radius)
    return FreeSpace(scene.centers, scene.inflated_radii, scene.repulsion.d, box)


def shrunk_box(arena: tuple[Point, Point], margin: float) -> tuple[float, float, float, float]:
    """``(x0, y0, wx, wy)``: the corner and the widths of ``arena`` shrunk by ``margin`` (points are
    ``x0 + wx u``)."""
    (x0, y0), (x1, y1) = arena
    return (x0 + margin, y0 + margin, x1 - x0 - 2 * margin, y1 - y0 - 2 * margin)
