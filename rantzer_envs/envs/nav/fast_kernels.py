"""Compiled (numba) twins of the batched version 1 step: one pass per robot instead of one numpy pass per rule.

The batched env's numpy kernels (:mod:`~rantzer_envs.world.contact`, :mod:`~rantzer_envs.world.sensing`,
:mod:`~rantzer_envs.envs.nav.pipeline`) are the reference; these loops apply the same formulas in the same
operation order to one robot at a time, so the results agree bit for bit (``tests/envs/test_nav_fast.py``
checks it on seeded rollouts). They are compiled with ``numba.njit(cache=True)``: single-threaded, without
``fastmath`` (no reassociation, no fused multiply-add), so every float is rounded as numpy rounds it.

This module imports numba: import it only when numba is installed (``pip install rantzer_envs[fast]``; see
:func:`~rantzer_envs.envs.nav.vector.resolve_kernels`).

The step calls three kernels, in this order:

* :func:`sweep_rows`: saturate the action, the displacement, the exact swept contact against the row's
  discs and the walls, the back-off (the rows' new positions and collided flags; nothing else is written, so
  a bad action leaves the env as it was);
* :func:`sense_rows` (after the auto-resets): the overlap stay-put at the final positions, then the sensing
  straight into the float32 observations (goal, the ``K`` nearest in range, the wall rows), the goal distance,
  the clearance and the count in range;
* :func:`reward_rows`: the outcome, the reward terms, the reward and the truncation.

The resets and the shared index have theirs: :func:`load_scenes` (drawn scenes into the rows' slots) and
:func:`update_slots` (the candidates of a shared index,
:meth:`~rantzer_envs.world.candidates.SlotCandidates.update`). Each is tested against its numpy twin. The
episode sampler's twin is :mod:`rantzer_envs.scenes.sampling_kernels`.

A kernel's loops over the ``B`` robots of slot-major ``(C, B)`` arrays run slot by slot (branch-free, so they
vectorize); a loop that visits the slots of one robot after another (the table, a candidate update) touches
lines ``8 B`` bytes apart, which share few cache sets, so its scratch rows are padded (``vector_fast``) or it
writes slot by slot.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: No ``fastmath``, no ``parallel``; numpy's error model (a float division by zero gives inf, as in numpy: no
#: check per division; the kernels divide only by non-zero values).
_jit = numba.njit(cache=True, error_model="numpy")
#: The helpers: inlined into their callers (a call passing arrays would count references at every call).
_inline = numba.njit(cache=True, error_model="numpy", inline="always")


@_inline
def disc_offset(cx: float, cy: float, x: float, y: float) -> tuple[float, float, float]:
    """The offset ``(ox, oy)`` of a disc centre from ``(x, y)`` and its square length, summed in numpy's order."""
    ox = cx - x
    oy = cy - y
    d2 = ox * ox
    d2 += oy * oy
    return ox, oy, d2


@_inline
def _not_finite_rows(actions: np.ndarray) -> int:
    """How many rows of ``actions`` ``(B, 2)`` hold a value that is not finite."""
    bad = 0
    for i in range(actions.shape[0]):
        if not (math.isfinite(actions[i, 0]) and math.isfinite(actions[i, 1])):
            bad += 1
    return bad


@_inline
def _wall_clearance(x: float, y: float, x0: float, y0: float, x1: float, y1: float, rho: float) -> float:
    """The robot disc's clearance to the nearest wall of the arena ``[x0, x1] x [y0, y1]`` (negative outside)."""
    return min(min(x - x0, x1 - x), min(y - y0, y1 - y)) - rho


@_jit
def sweep_rows(
    q: np.ndarray,
    actions: np.ndarray,
    step_len: float,
    cx: np.ndarray,
    cy: np.ndarray,
    radius: np.ndarray,
    inner_lo: np.ndarray,
    inner_hi: np.ndarray,
    reach_factor: float,
    floor: float,
    skin: float,
    new: np.ndarray,
    collided: np.ndarray,
    scratch: np.ndarray,
) -> int:
    """The motion of every robot: ``new`` ``(B, 2)`` and ``collided`` ``(B,)`` (outputs).

    ``actions`` ``(B, 2)`` float64; ``cx, cy, radius`` the slot-major discs ``(C, B)`` (the squared radii are
    ``radius * radius``, as the env's ``r2`` tables hold them: not read, a quarter less memory traffic);
    ``inner_lo``, ``inner_hi`` ``(B, 2)`` the arena shrunk by the robot radius; ``reach_factor = 1 + slack``
    and ``floor`` the candidate filter of :func:`~rantzer_envs.world.contact.sweep_geometry`; ``skin`` the
    back-off distance; ``scratch`` ``(7, B)`` float64. Returns the number of rows whose action is not finite (then
    nothing is written).
    """
    n = q.shape[0]
    c = cx.shape[0]
    bad = _not_finite_rows(actions)
    if bad:
        return bad
    xs, ys, dxs, dys = scratch[0], scratch[1], scratch[2], scratch[3]
    aas, reaches, alphas = scratch[4], scratch[5], scratch[6]
    for i in range(n):
        # pipeline.saturate: clip to the Box, then into the unit disc; pipeline.displacement
        ax = min(1.0, max(-1.0, actions[i, 0]))
        ay = min(1.0, max(-1.0, actions[i, 1]))
        n2 = ax * ax + ay * ay
        nrm = math.sqrt(max(n2, 1.0))
        dx = step_len * (ax / nrm)
        dy = step_len * (ay / nrm)
        a = dx * dx + dy * dy
        reach = math.sqrt(a)
        reach *= reach_factor
        reach += floor
        xs[i] = q[i, 0]
        ys[i] = q[i, 1]
        dxs[i] = dx
        dys[i] = dy
        aas[i] = a
        reaches[i] = reach
        alphas[i] = 1.0
    # contact.sweep_geometry / disc_contacts from the geometry at q: slot by slot, branch-free along the rows
    for j in range(c):
        for i in range(n):
            ox, oy, d2 = disc_offset(cx[j, i], cy[j, i], xs[i], ys[i])
            rad = radius[j, i]
            surface = math.sqrt(d2)
            surface -= rad
            cc = d2 - rad * rad
            bp = ox * dxs[i] + oy * dys[i]
            disc = bp * bp - aas[i] * cc
            t = cc / (math.sqrt(disc) + bp)
            al = alphas[i]
            take = (surface <= reaches[i]) & (bp > 0.0) & (disc >= 0.0) & (t < al)
            alphas[i] = t if take else al
    for i in range(n):
        x = xs[i]
        y = ys[i]
        dx = dxs[i]
        dy = dys[i]
        alpha = alphas[i]
        # contact.wall_contacts
        if dx > 0.0:
            alpha = min(alpha, (inner_hi[i, 0] - x) / dx)
        elif dx < 0.0:
            alpha = min(alpha, (inner_lo[i, 0] - x) / dx)
        if dy > 0.0:
            alpha = min(alpha, (inner_hi[i, 1] - y) / dy)
        elif dy < 0.0:
            alpha = min(alpha, (inner_lo[i, 1] - y) / dy)
        # vector_motion._back_off with pipeline.back_off
        hit = alpha < 1.0
        if hit:
            frac = max(0.0, alpha - skin / math.sqrt(dx * dx + dy * dy))
            new[i, 0] = x + frac * dx
            new[i, 1] = y + frac * dy
        else:
            new[i, 0] = x + dx
            new[i, 1] = y + dy
        collided[i] = hit
    return bad


@_inline
def _surfaces(
    i: int, x: float, y: float, cx: np.ndarray, cy: np.ndarray, radius: np.ndarray, surf: np.ndarray, rng: float
) -> tuple[float, int]:
    """Robot ``i``'s surface distances at ``(x, y)`` into ``surf[:, i]``; their minimum and the count <= ``rng``."""
    best = np.inf
    cnt = 0
    for j in range(cx.shape[0]):
        d2 = disc_offset(cx[j, i], cy[j, i], x, y)[2]
        s = math.sqrt(d2)
        s -= radius[j, i]
        surf[j, i] = s
        best = s if s < best else best
        cnt += s <= rng
    return best, cnt


@_inline
def _heading_trig(i: int, theta: float, trig: np.ndarray) -> tuple[float, float]:
    """``(cos theta, sin theta)`` of row ``i``'s heading, from the cache ``trig`` ``(3, B)`` (the heading it
    holds them for, its cosine, its sine) when it holds this heading (a zero is recomputed: ``sin(-0.0)`` keeps
    the sign), else computed and cached: the sensing's rotation and the next step's arc read one pair, and
    the arc writes the new heading's (:func:`arc_rows`). The twin of :func:`~rantzer_envs.envs.nav.heading.
    heading_trig`."""
    if theta == trig[0, i] and theta != 0.0:
        return trig[1, i], trig[2, i]
    ct = math.cos(theta)
    st = math.sin(theta)
    trig[0, i] = theta
    trig[1, i] = ct
    trig[2, i] = st
    return ct, st


@_jit
def sense_rows(
    q: np.ndarray,
    before: np.ndarray,
    resetting: np.ndarray,
    collided: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    radius: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    rho: np.ndarray,
    wall_rho: float,
    goal: np.ndarray,
    k: int,
    sensing_range: float,
    d: float,
    walls: bool,
    stay: bool,
    obs: np.ndarray,
    count: np.ndarray,
    dist: np.ndarray,
    clear: np.ndarray,
    surf: np.ndarray,
    scratch: np.ndarray,
    stayed: np.ndarray,
    theta: np.ndarray,
    trig: np.ndarray,
) -> int:
    """The final positions and what the robots sense there.

    With ``stay``, a row not in ``resetting`` whose disc at ``q`` touches or overlaps a disc or a wall stays
    at ``before`` (``q`` and ``collided`` updated in place, as ``vector_motion._move_local``). Then, as
    ``vector_motion._sense_local`` in table mode, every value of ``obs`` ``(B, size)`` float32 is written:
    the goal offset, the ``K`` nearest discs in range ``(dx, dy, R, 1)`` (nearest first, ties by slot; zero
    rows after them) and, with ``walls``, the wall rows of :func:`~rantzer_envs.world.walls.wall_rows`
    (radius ``wall_rho``); ``count`` (in range), ``dist`` (goal distance) and ``clear`` per row. ``surf``
    ``(C, B)`` and ``scratch`` ``(3, B)`` float64 are scratch; ``stayed`` ``(B,)`` (output) marks the rows that
    stayed put (their discs are those gathered at ``q``: a caller whose discs depend on the position
    re-gathers them there and senses again without ``stay``).

    A unicycle's headings ``theta`` ``(B,)`` (empty: a holonomic robot, the world frame) rotate every offset
    into its frame as it is written, in float64, then rounded once (:func:`~rantzer_envs.envs.nav.heading.
    to_robot_frame` of the float64 table, the zero rows included); their cosines and sines come from, and go
    to, the cache ``trig`` (:func:`_heading_trig`).

    Returns the first row where an obstacle with active repulsion (``beta < d``) would be dropped from the
    table (:func:`~rantzer_envs.world.sensing.too_many_active`), else -1.
    """
    n = q.shape[0]
    c = cx.shape[0]
    rotate = theta.shape[0] > 0
    ct = 1.0
    st = 0.0
    w = min(c, k)
    first_bad = -1
    base = 2 + 4 * k
    xs, ys, nearest = scratch[0], scratch[1], scratch[2]
    for i in range(n):
        xs[i] = q[i, 0]
        ys[i] = q[i, 1]
        nearest[i] = np.inf
        count[i] = 0
        stayed[i] = False
    # contact.geometry: the surface distances, slot by slot, branch-free along the rows
    for j in range(c):
        for i in range(n):
            d2 = disc_offset(cx[j, i], cy[j, i], xs[i], ys[i])[2]
            s = math.sqrt(d2)
            s -= radius[j, i]
            surf[j, i] = s
            nb = nearest[i]
            nearest[i] = s if s < nb else nb
            count[i] += s <= sensing_range
    order = np.empty(max(c, 1), dtype=np.int64)
    keys = np.empty(max(c, 1))
    for i in range(n):
        x = xs[i]
        y = ys[i]
        wall = _wall_clearance(x, y, lo[i, 0], lo[i, 1], hi[i, 0], hi[i, 1], rho[i])
        if stay and not resetting[i] and min(wall, nearest[i]) <= 0.0:  # never end inside: stay put
            x = before[i, 0]
            y = before[i, 1]
            q[i, 0] = x
            q[i, 1] = y
            collided[i] = True
            stayed[i] = True
            wall = _wall_clearance(x, y, lo[i, 0], lo[i, 1], hi[i, 0], hi[i, 1], rho[i])
            nearest[i], count[i] = _surfaces(i, x, y, cx, cy, radius, surf, sensing_range)
        gx = goal[i, 0] - x
        gy = goal[i, 1] - y
        if rotate:
            ct, st = _heading_trig(i, theta[i], trig)
            obs[i, 0] = ct * gx + st * gy
            obs[i, 1] = ct * gy - st * gx
        else:
            obs[i, 0] = gx
            obs[i, 1] = gy
        m = 0  # sensing.sense_geometry: the K nearest in range, nearest first (ties by slot)
        if count[i]:
            for j in range(c):  # the candidates in range, in slot order
                s = surf[j, i]
                if s <= sensing_range:
                    keys[m] = s
                    order[m] = j
                    m += 1
            dropped_active = False
            for p in range(m):  # the rank of each: a stable sort, branch-free (m is small)
                kp = keys[p]
                rank = 0
                for r in range(m):
                    kr = keys[r]
                    rank += (kr < kp) | ((kr == kp) & (r < p))
                j = order[p]
                if rank < w:
                    col = 2 + 4 * rank
                    ox = cx[j, i] - x
                    oy = cy[j, i] - y
                    if rotate:
                        obs[i, col] = ct * ox + st * oy
                        obs[i, col + 1] = ct * oy - st * ox
                    else:
                        obs[i, col] = ox
                        obs[i, col + 1] = oy
                    obs[i, col + 2] = radius[j, i]
                    obs[i, col + 3] = 1.0
                else:  # beyond the table: dropped
                    dropped_active |= _active(cx[j, i] - x, cy[j, i] - y, radius[j, i], d)
            if dropped_active and first_bad < 0:
                first_bad = i
            m = min(m, w)
        obs[i, 2 + 4 * m : base] = 0.0  # a slice: filled like memset (a loop of scalar stores is 6x slower)
        if rotate and m < k and ct < 0.0:  # the padding rows' rotated zeros: +0 (the slice's) unless ct < 0
            z0 = ct * 0.0 + st * 0.0
            z1 = ct * 0.0 - st * 0.0
            for p in range(m, k):
                obs[i, 2 + 4 * p] = z0
                obs[i, 3 + 4 * p] = z1
        near = nearest[i]
        clear[i] = min(min(wall, near if near <= sensing_range else np.inf), sensing_range)
        dist[i] = math.sqrt(gx * gx + gy * gy)
        if walls:
            vals = _wall_rows(x, y, lo[i, 0], lo[i, 1], hi[i, 0], hi[i, 1], sensing_range, wall_rho)
            if rotate:
                for col in range(0, 12, 3):
                    u = vals[col]
                    v = vals[col + 1]
                    obs[i, base + col] = ct * u + st * v
                    obs[i, base + col + 1] = ct * v - st * u
                    obs[i, base + col + 2] = vals[col + 2]
            else:
                for col in range(12):
                    obs[i, base + col] = vals[col]
    return first_bad


@_inline
def _active(ox: float, oy: float, r: float, d: float) -> bool:
    """Whether the zone of a disc at offset ``(ox, oy)`` is active, ``beta = |c - q|^2 - R^2 < d``."""
    d2 = ox * ox
    d2 += oy * oy
    return d2 - r * r < d


@_inline
def _segment(u: float, v: float, sensing_range: float, rho: float) -> tuple[float, float, float]:
    """One wall row ``(u, v, 1)`` if the robot disc is within range of the wall's nearest point ``(u, v)``
    away, else zeros (walls.wall_rows outside the arena)."""
    if math.sqrt(u * u + v * v) - rho <= sensing_range:
        return u, v, 1.0
    return 0.0, 0.0, 0.0


@_inline
def _wall_rows(
    x: float, y: float, x0: float, y0: float, x1: float, y1: float, sensing_range: float, rho: float
) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float]:
    """walls.wall_rows of a robot at ``(x, y)`` in the arena ``[x0, x1] x [y0, y1]``: ``(dx, dy, valid)`` of
    ``x = x0, x = x1, y = y0, y = y1`` (scalars only: helpers that take arrays cost a reference count)."""
    ax = x0 - x
    ay = y0 - y
    bx = x1 - x
    by = y1 - y
    if ax > 0.0 or ay > 0.0 or bx < 0.0 or by < 0.0:  # outside the arena: the nearest points of the segments
        px = min(max(x, x0), x1) - x
        py = min(max(y, y0), y1) - y
        u0, v0, m0 = _segment(ax, py, sensing_range, rho)
        u1, v1, m1 = _segment(bx, py, sensing_range, rho)
        u2, v2, m2 = _segment(px, ay, sensing_range, rho)
        u3, v3, m3 = _segment(px, by, sensing_range, rho)
        return u0, v0, m0, u1, v1, m1, u2, v2, m2, u3, v3, m3
    # inside: each wall straight across (walls.wall_rows)
    k0 = abs(ax) - rho <= sensing_range
    k1 = abs(bx) - rho <= sensing_range
    k2 = abs(ay) - rho <= sensing_range
    k3 = abs(by) - rho <= sensing_range
    return (
        ax if k0 else 0.0,
        0.0,
        1.0 if k0 else 0.0,
        bx if k1 else 0.0,
        0.0,
        1.0 if k1 else 0.0,
        0.0,
        ay if k2 else 0.0,
        1.0 if k2 else 0.0,
        0.0,
        by if k3 else 0.0,
        1.0 if k3 else 0.0,
    )


@_jit
def reward_rows(
    dist: np.ndarray,
    prev: np.ndarray,
    now: np.ndarray,
    collided: np.ndarray,
    resetting: np.ndarray,
    steps: np.ndarray,
    max_steps: int,
    tolerance: float,
    w_progress: float,
    w_time: float,
    w_goal: float,
    w_collision: float,
    terms: np.ndarray,
    reward: np.ndarray,
    success: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
) -> None:
    """The step's outcome and reward (``vector.step`` with :mod:`~rantzer_envs.envs.nav.pipeline`): rows in
    ``resetting`` started an episode (no collision, no success, zero terms); ``collided`` is masked in place;
    ``terms`` ``(4, B)`` in :data:`~rantzer_envs.envs.nav.pipeline.REWARD_TERMS` order; ``max_steps < 0``:
    no truncation."""
    time = -w_time
    for i in range(dist.shape[0]):
        keep = not resetting[i]
        hit = collided[i] and keep
        collided[i] = hit
        ok = dist[i] <= tolerance and not hit and keep
        success[i] = ok
        terminated[i] = (ok or hit) and keep
        p = w_progress * (prev[i] - now[i]) if keep else 0.0
        t = time if keep else 0.0
        g = w_goal * (1.0 if ok else 0.0)
        col = 0.0 - w_collision * (1.0 if hit else 0.0)
        terms[0, i] = p
        terms[1, i] = t
        terms[2, i] = g
        terms[3, i] = col
        reward[i] = p + t + g + col
        truncated[i] = max_steps >= 0 and steps[i] >= max_steps and keep


@_jit
def update_slots(
    q: np.ndarray,
    origin: np.ndarray,
    cell: float,
    nx: int,
    ny: int,
    cells: np.ndarray,
    table: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    radius: np.ndarray,
    data: np.ndarray,
    moved: np.ndarray,
) -> tuple[int, int]:
    """:meth:`~rantzer_envs.world.candidates.SlotCandidates.update` of every robot at ``q`` ``(B, 2)``: a robot
    whose cell (:meth:`~rantzer_envs.scenes.spatial.ObstacleIndex.cells`, the empty last cell off the grid)
    differs from ``cells[b]`` gets the discs of that cell's row of ``table`` ``(cells + 1, C)`` (ids, -1: the
    padding disc at the end of ``cx, cy, radius``) in ``data[:, :, b]`` (centres, radius, squared radius).
    ``moved`` ``(B,)`` int64 is scratch. Returns the number of robots regathered and the sum of the first ids
    of their cells.

    A first pass finds the robots that changed cell and loads the first id of each new cell (independent
    loads: the table rows, one cache line each, arrive together instead of one miss after another).
    """
    off = nx * ny
    width = table.shape[1]
    count = 0
    touch = 0
    for b in range(q.shape[0]):
        fx = math.floor((q[b, 0] - origin[0]) / cell)
        fy = math.floor((q[b, 1] - origin[1]) / cell)
        c = int(fx * ny + fy) if (fx >= 0.0 and fx < nx and fy >= 0.0 and fy < ny) else off
        if c != cells[b]:
            cells[b] = c
            moved[count] = b
            count += 1
            touch += table[c, 0]
    last = cx.shape[0] - 1
    for j in range(width):  # slot by slot: the slots of one robot are B apart, on few cache sets (a robot at a
        for k in range(count):  # time would evict its lines before the next robot reuses them)
            b = moved[k]
            o = table[cells[b], j]
            if o < 0:
                o = last
            r = radius[o]
            data[0, j, b] = cx[o]
            data[1, j, b] = cy[o]
            data[2, j, b] = r
            data[3, j, b] = r * r
    return count, touch  # `touch` is returned so that the first pass's loads are kept


@_jit
def load_scenes(
    rows: np.ndarray,
    drawn_cx: np.ndarray,
    drawn_cy: np.ndarray,
    drawn_radius: np.ndarray,
    robot_radius: float,
    cx: np.ndarray,
    cy: np.ndarray,
    radius: np.ndarray,
    r2: np.ndarray,
    mask: np.ndarray,
    raw: np.ndarray,
) -> None:
    """``vector_rows._load_draws``'s obstacle slots: row ``rows[k]`` gets scene ``k``'s discs ``(k, M)``
    (centres, radii inflated by ``robot_radius``, their squares, the mask, the own radii) in slots ``:M``."""
    m = drawn_cx.shape[1]
    for k in range(rows.shape[0]):
        b = rows[k]
        for j in range(m):
            inflated = drawn_radius[k, j] + robot_radius
            cx[j, b] = drawn_cx[k, j]
            cy[j, b] = drawn_cy[k, j]
            radius[j, b] = inflated
            r2[j, b] = inflated * inflated
            mask[j, b] = True
            raw[j, b] = drawn_radius[k, j]


# -- a robot that cannot move sideways: the command, the exact arc, its swept contact ---------------------------
@_inline
def _smallest_root(a: float, bp: float, c: float) -> float:
    """contact.smallest_root of one quadratic ``a s^2 - 2 bp s + c`` (``inf``: none)."""
    disc = bp * bp - a * c
    root = math.sqrt(max(disc, 0.0))
    if bp > 0.0 and disc >= 0.0:
        return c / (root + bp)
    if a < 0.0:
        return (bp - root) / a
    return np.inf


@_inline
def _wrap_shifted(y: float) -> float:
    """``y % (2 pi)`` (kinematics.wrap_angle before its ``- pi``): ``y`` itself in ``(0, 2 pi)``, where the
    remainder is exact, without the remainder's call (a third of the arc's motion)."""
    tau = 2.0 * math.pi
    if 0.0 < y < tau:
        return y
    return y % tau


@_jit
def arc_rows(
    q: np.ndarray,
    theta: np.ndarray,
    actions: np.ndarray,
    command: np.ndarray,
    diff_drive: bool,
    v_max: float,
    omega_max: float,
    wheel_base: float,
    forward_only: bool,
    accel: float,
    alpha: float,
    dt: float,
    cx: np.ndarray,
    cy: np.ndarray,
    radius: np.ndarray,
    inner_lo: np.ndarray,
    inner_hi: np.ndarray,
    reach_factor: float,
    floor: float,
    skin: float,
    piece_turn: float,
    new: np.ndarray,
    new_theta: np.ndarray,
    collided: np.ndarray,
    scratch: np.ndarray,
    trig: np.ndarray,
) -> int:
    """The motion of every unicycle (or differential drive): ``new`` ``(B, 2)``, ``new_theta`` and ``collided``
    ``(B,)`` (outputs), and the commands ``command`` ``(B, 2)`` (read as the last ones, written).

    The twin of ``vector_motion.NumpyStep.command`` (:meth:`rantzer_envs.core.kinematics.Kinematics.command`:
    the clipped, scaled command, within ``accel dt`` and ``alpha dt`` of the last one; ``accel`` or ``alpha <
    0``: no limit) and of :func:`~rantzer_envs.envs.nav.heading.unicycle_advance_geometry` (the exact contact
    along the arc, :func:`~rantzer_envs.world.contact.sweep_arc_geometry`, and the motion held up to it, backed
    off by ``skin`` of arc length). A row turning by more than ``piece_turn`` in the step is not swept here:
    ``collided`` is left False and ``new`` unwritten for it, and the return value counts those rows (the caller
    sweeps them in pieces). Returns ``-(rows whose action is not finite)`` when there is one (then nothing is
    written). ``scratch`` ``(8, B)`` float64; ``trig`` the headings' cosines and sines (:func:`_heading_trig`),
    read, and written for the new headings of the rows swept here (the angle-addition formulas of
    :func:`~rantzer_envs.core.kinematics.unicycle_motion_trig`, in the same order: the same bits).
    """
    n = q.shape[0]
    c = cx.shape[0]
    bad = _not_finite_rows(actions)
    if bad:
        return -bad
    xs, ys, cts, sts = scratch[0], scratch[1], scratch[2], scratch[3]
    vs, ws, reaches, best = scratch[4], scratch[5], scratch[6], scratch[7]
    turning = 0
    for i in range(n):
        a0 = min(1.0, max(-1.0, actions[i, 0]))
        a1 = min(1.0, max(-1.0, actions[i, 1]))
        if diff_drive:
            left = a0 * v_max
            right = a1 * v_max
            v = 0.5 * (right + left)
            w = (right - left) / wheel_base
            if forward_only:
                v = max(v, 0.0)
        else:
            v = (max(a0, 0.0) if forward_only else a0) * v_max
            w = a1 * omega_max
        if accel >= 0.0:
            dv = accel * dt
            v = min(max(v, command[i, 0] - dv), command[i, 0] + dv)
        if alpha >= 0.0:
            dw = alpha * dt
            w = min(max(w, command[i, 1] - dw), command[i, 1] + dw)
        command[i, 0] = v
        command[i, 1] = w
        xs[i] = q[i, 0]
        ys[i] = q[i, 1]
        ct, st = _heading_trig(i, theta[i], trig)
        cts[i] = ct
        sts[i] = st
        vs[i] = v
        ws[i] = w
        reach = abs(v) * dt
        reach *= reach_factor
        reach += floor
        reaches[i] = reach
        best[i] = np.inf
    # the discs within reach, slot by slot (contact.sweep_arc_geometry)
    for j in range(c):
        for i in range(n):
            ox, oy, d2 = disc_offset(cx[j, i], cy[j, i], xs[i], ys[i])
            rad = radius[j, i]
            surface = math.sqrt(d2)
            surface -= rad
            if surface <= reaches[i]:
                ce = cts[i]
                se = sts[i]
                v = vs[i]
                w = ws[i]
                me = -(ox * ce + oy * se)
                mn = ox * se - oy * ce
                cc = max(d2 - rad * rad, 0.0)
                root = _smallest_root(v * v + w * v * mn + 0.25 * w * w * cc, -v * me, cc)
                if root < best[i]:
                    best[i] = root
    for i in range(n):
        x = xs[i]
        y = ys[i]
        v = vs[i]
        w = ws[i]
        th = theta[i]
        if abs(w) * dt > piece_turn:
            turning += 1
            collided[i] = False
            new_theta[i] = th
            continue
        ct = cts[i]
        st = sts[i]
        reach = reaches[i]
        b = best[i]
        h0 = inner_hi[i, 0] - x
        h1 = x - inner_lo[i, 0]
        h2 = inner_hi[i, 1] - y
        h3 = y - inner_lo[i, 1]
        if min(min(h0, h1), min(h2, h3)) <= reach:  # the four walls (outward normals +x, -x, +y, -y)
            h0 = max(h0, 0.0)
            h1 = max(h1, 0.0)
            h2 = max(h2, 0.0)
            h3 = max(h3, 0.0)
            r0 = _smallest_root(0.25 * h0 * w * w - 0.5 * v * w * -st, 0.5 * v * ct, h0)
            r1 = _smallest_root(0.25 * h1 * w * w - 0.5 * v * w * st, 0.5 * v * -ct, h1)
            r2 = _smallest_root(0.25 * h2 * w * w - 0.5 * v * w * ct, 0.5 * v * st, h2)
            r3 = _smallest_root(0.25 * h3 * w * w - 0.5 * v * w * -ct, 0.5 * v * -st, h3)
            b = min(b, min(min(r0, r1), min(r2, r3)))
        al = 1.0
        if math.isfinite(b):  # contact._arc_time with kinematics.atanc
            z = 0.5 * w * b
            t_arc = b * (math.atan(z) / z if z != 0.0 else 1.0)
            al = min(t_arc / dt, 1.0)
        t = al * dt
        hit = t < dt
        # heading._advance: held up to the contact, backed off by the skin (arc length)
        held = dt
        if hit:
            speed = abs(v)
            back = skin / speed if speed > 0.0 else 0.0
            held = max(0.0, t - back)
        # kinematics.unicycle_motion_trig: the chord's direction and the new heading by angle addition
        turn = w * held
        half = 0.5 * turn
        ch = math.cos(half)
        sh = math.sin(half)
        chord = v * held
        chord = chord * (sh / half if half != 0.0 else 1.0)
        dc = ct * ch - st * sh
        ds = st * ch + ct * sh
        new[i, 0] = x + chord * dc
        new[i, 1] = y + chord * ds
        nc = dc * ch - ds * sh
        ns = ds * ch + dc * sh
        inv = 1.0 / math.sqrt(nc * nc + ns * ns)
        th = _wrap_shifted(th + turn + math.pi) - math.pi
        new_theta[i] = th
        trig[0, i] = th
        trig[1, i] = nc * inv
        trig[2, i] = ns * inv
        collided[i] = hit
    return turning
