"""Compiled (numba) twins of the formation_v1 step: one pass per copy instead of one numpy pass per rule.

The numpy engine (:mod:`~rantzer_envs.envs.formation.v1.engine`, its kernels
:mod:`~rantzer_envs.envs.formation.v1.kernels` and the navigation world :mod:`~rantzer_envs.world.contact`,
:mod:`~rantzer_envs.world.sensing`, :mod:`~rantzer_envs.world.walls`) is the reference; these loops apply the same
formulas in the same operation order to one copy at a time, so the results agree bit for bit
(``tests/envs/test_formation_v1_fast.py`` checks it on seeded rollouts with contacts and resets). Compiled with
``numba.njit(cache=True)``: single-threaded, no ``fastmath`` (no reassociation, no fused multiply-add), numpy's
error model, so every float is rounded as numpy rounds it. The copies are independent (robot pairs never cross
copies), so running the numpy engine's global rounds copy by copy gives the same positions.

Two kernels per step, for the table observation mode, fixed scenes of at most
:data:`~rantzer_envs.envs.nav.single.SCAN_LIMIT` obstacles (per-robot slot arrays) and at most
:data:`~rantzer_envs.envs.formation.v1.kernels.BRUTE_FORCE_MAX` robots per copy (all pairs):

* :func:`move_rows`: saturate the action, the displacement, the swept contact against the robot's discs and
  the walls, the back-off, the hold-back of the robots in contact (:func:`~rantzer_envs.envs.formation.v1.
  kernels.hold_back`) and the exact check of the final positions (the engine's ``_settle``);
* :func:`observe_rows`: the formation errors, ``gamma`` and the goal potential, the ``K`` nearest robots, the
  ``K_o`` nearest obstacles and the wall rows, written scaled into the float32 observations, and the success of
  every copy.

This module imports numba: import it only when numba is installed (``pip install rantzer_envs[fast]``; see
:func:`~rantzer_envs.envs.formation.v1.compiled.compiled_kernels`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rantzer_envs.envs.nav.fast_kernels import disc_offset

_jit = numba.njit(cache=True, error_model="numpy")
_inline = numba.njit(cache=True, error_model="numpy", inline="always")

#: :func:`observe_rows` status codes: all written; a robot dropped an active robot (``max_sensed`` too small), an
#: active obstacle (``max_obstacles`` too small), or a robot lies outside its arena (the numpy path handles all
#: three: it raises the errors, and writes the general wall rows).
OK, ROBOT_OVERFLOW, OBSTACLE_OVERFLOW, OUTSIDE = 0, 1, 2, 3


@_inline
def _pairwise_sum(a: np.ndarray, n: int) -> float:
    """``a[:n].sum()`` as numpy sums a contiguous row (its pairwise summation, blocks of 8, up to 128 entries)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - (n % 8):
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


#: Relative margin of :func:`_far`: far above the rounding of ``sqrt(d2) - R`` (a few 1e-16 relative).
_FAR_MARGIN = 1.0 + 1e-9


@_inline
def _far(d2: float, radius: float, limit: float) -> bool:
    """Whether ``sqrt(d2) - radius > limit`` certainly (``radius > 0``, ``limit >= 0``), without the square root:
    ``d2`` beyond ``((radius + limit) (1 + 1e-9))^2``. Skipping the discs it finds changes no result (each test
    it stands in for is false for them); the others are tested exactly."""
    bound = (radius + limit) * _FAR_MARGIN
    return d2 > bound * bound


@_inline
def _pair_time(s0: float, s1: float, v0: float, v1: float, contact: float) -> float:
    """:func:`~rantzer_envs.envs.formation.physics.contact_times` of one pair: the first ``t`` in ``[0, 1]`` with
    ``|s + t v| = contact`` (``inf`` if none)."""
    b = s0 * v0 + s1 * v1
    c = (s0 * s0 + s1 * s1) - contact * contact
    a = v0 * v0 + v1 * v1
    bp = -b
    disc = bp * bp - a * c
    if bp > 0.0 and disc >= 0.0:
        th = c / (math.sqrt(disc) + bp)
        if th <= 1.0:
            return max(th, 0.0)
    return math.inf


@_jit
def copy_pairs(q: np.ndarray, r0: int, n: int, reach: float, pi: np.ndarray, pj: np.ndarray) -> int:
    """The pairs ``(i, j)``, ``i < j``, of the copy of rows ``r0 .. r0 + n - 1`` at most ``reach`` apart, in the
    order of :func:`~rantzer_envs.envs.formation.physics.all_pairs` (written into ``pi``, ``pj``); their count."""
    count = 0
    rr = reach * reach
    for i in range(r0, r0 + n):
        for j in range(i + 1, r0 + n):
            s0 = q[i, 0] - q[j, 0]
            s1 = q[i, 1] - q[j, 1]
            if s0 * s0 + s1 * s1 <= rr:
                pi[count] = i
                pj[count] = j
                count += 1
    return count


@_inline
def _disc(obstacles: np.ndarray, b: int, c: int, x: float, y: float, robot_radius: float) -> tuple[float, ...]:
    """Disc ``c`` of copy ``b`` seen from ``(x, y)``: :func:`~rantzer_envs.envs.nav.fast_kernels.disc_offset` and
    its radius inflated by ``robot_radius`` (the engine's slot arithmetic, in its order)."""
    ox, oy, d2 = disc_offset(obstacles[b, c, 0], obstacles[b, c, 1], x, y)
    return ox, oy, d2, obstacles[b, c, 2] + robot_radius


@_inline
def _surface_within(d2: float, inflated: float, limit: float) -> float:
    """The surface distance ``sqrt(d2) - inflated`` of a disc that :func:`_far` does not rule out within ``limit``
    (finite), ``inf`` for one it does."""
    if _far(d2, inflated, limit):
        return math.inf
    return math.sqrt(d2) - inflated


@_inline
def _insert_sorted(keys: np.ndarray, ids: np.ndarray, count: int, key: float, ident: int) -> int:
    """Insert ``(key, ident)`` into the first ``count`` entries of ``keys``, ``ids``, kept sorted by key, then id
    (insertion sort); returns the new count."""
    pos = count
    while pos > 0 and (keys[pos - 1] > key or (keys[pos - 1] == key and ids[pos - 1] > ident)):
        keys[pos] = keys[pos - 1]
        ids[pos] = ids[pos - 1]
        pos -= 1
    keys[pos] = key
    ids[pos] = ident
    return count + 1


@_jit
def move_rows(
    q: np.ndarray,
    actions: np.ndarray,
    step_length: float,
    resetting: np.ndarray,
    n: int,
    obstacles: np.ndarray,
    inner_lo: np.ndarray,
    inner_hi: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    floor: float,
    slack: float,
    skin: float,
    pair_reach: float,
    contact: float,
    rounds: int,
    robot_radius: float,
    new: np.ndarray,
    collided: np.ndarray,
) -> None:
    """The motion of every robot: ``new`` ``(R, 2)`` and ``collided`` ``(R,)`` (outputs; nothing else is written).

    ``q`` ``(R, 2)`` the positions (rows ``b N .. b N + N - 1`` are copy ``b``), ``actions`` ``(R, 2)`` float64
    (finite), ``resetting`` ``(B,)`` the copies that stay put (auto-reset at this step); ``obstacles``
    ``(B, M, 3)`` each copy's discs (centre, radius; inflated by ``robot_radius`` here, as the engine inflates
    its slots: the same floats); ``inner_lo``, ``inner_hi``
    ``(R, 2)`` the arena shrunk by the robot radius, ``lo``, ``hi`` the arena; ``floor``, ``slack``: the sweep's
    candidate filter (:func:`~rantzer_envs.world.contact.sweep_geometry`); ``skin`` the back-off distance;
    ``pair_reach`` the robot pairs' reach; ``contact = 2 r_a``; ``rounds``: the hold-back rounds.
    """
    rows = q.shape[0]
    num_envs = rows // n
    c_count = obstacles.shape[1]
    dx = np.empty(rows)
    dy = np.empty(rows)
    frac = np.empty(rows)
    first = np.empty(rows)
    stuck = np.zeros(rows, dtype=np.bool_)
    bad = np.zeros(rows, dtype=np.bool_)
    m = n * (n - 1) // 2
    pi = np.empty(m, dtype=np.int64)
    pj = np.empty(m, dtype=np.int64)
    cc = contact * contact
    for b in range(num_envs):
        r0 = b * n
        # displacement (saturate, scale) and the static contacts of each robot
        for r in range(r0, r0 + n):
            if resetting[b]:
                ddx = 0.0
                ddy = 0.0
            else:
                ax = min(1.0, max(-1.0, actions[r, 0]))
                ay = min(1.0, max(-1.0, actions[r, 1]))
                norm = math.sqrt(max(ax * ax + ay * ay, 1.0))
                ddx = (ax / norm) * step_length
                ddy = (ay / norm) * step_length
            dx[r] = ddx
            dy[r] = ddy
            x = q[r, 0]
            y = q[r, 1]
            a = ddx * ddx + ddy * ddy
            reach = math.sqrt(a)
            reach *= 1.0 + slack
            reach += floor
            alpha = 1.0
            for c in range(c_count):
                ox, oy, d2, inflated = _disc(obstacles, b, c, x, y, robot_radius)
                surface = _surface_within(d2, inflated, reach)
                if surface <= reach:
                    cq = d2 - inflated * inflated
                    bp = ox * ddx + oy * ddy
                    disc = bp * bp - a * cq
                    if bp > 0.0 and disc >= 0.0:
                        alpha = min(alpha, cq / (math.sqrt(disc) + bp))
            tx = math.inf
            if ddx > 0.0:
                tx = (inner_hi[r, 0] - x) / ddx
            elif ddx < 0.0:
                tx = (inner_lo[r, 0] - x) / ddx
            ty = math.inf
            if ddy > 0.0:
                ty = (inner_hi[r, 1] - y) / ddy
            elif ddy < 0.0:
                ty = (inner_lo[r, 1] - y) / ddy
            alpha = min(min(alpha, tx), ty)
            collided[r] = alpha < 1.0
            frac[r] = max(0.0, alpha - skin / math.sqrt(ddx * ddx + ddy * ddy)) if alpha < 1.0 else 1.0
        # robot-robot: hold back the robots in contact (kernels.hold_back, this copy's rounds)
        p_count = copy_pairs(q, r0, n, pair_reach, pi, pj)
        k = 0
        while p_count > 0:
            for r in range(r0, r0 + n):
                first[r] = math.inf
            hit = False
            for p in range(p_count):
                i = pi[p]
                j = pj[p]
                v0 = dx[i] * frac[i] - dx[j] * frac[j]
                v1 = dy[i] * frac[i] - dy[j] * frac[j]
                t = _pair_time(q[i, 0] - q[j, 0], q[i, 1] - q[j, 1], v0, v1, contact)
                if t <= 1.0:
                    hit = True
                    first[i] = min(first[i], t)
                    first[j] = min(first[j], t)
            if not hit:
                break
            for r in range(r0, r0 + n):
                if first[r] <= 1.0:
                    collided[r] = True
                    if k < rounds:
                        m0 = dx[r] * frac[r]
                        m1 = dy[r] * frac[r]
                        if m0 * m0 + m1 * m1 > 0.0:
                            frac[r] *= max(0.0, first[r] - skin / math.sqrt(m0 * m0 + m1 * m1))
                        else:
                            frac[r] *= 0.0
                    else:
                        frac[r] = 0.0
            k += 1
        for r in range(r0, r0 + n):
            if frac[r] < 1.0:
                new[r, 0] = q[r, 0] + frac[r] * dx[r]
                new[r, 1] = q[r, 1] + frac[r] * dy[r]
            else:
                new[r, 0] = q[r, 0] + dx[r]
                new[r, 1] = q[r, 1] + dy[r]
            stuck[r] = False
        # exact check of the final positions: robots overlapping a disc, a wall or a robot stay put (again)
        while True:
            for r in range(r0, r0 + n):
                x = new[r, 0]
                y = new[r, 1]
                over = False
                for c in range(c_count):
                    ox, oy, d2, inflated = _disc(obstacles, b, c, x, y, robot_radius)
                    if not _far(d2, inflated, 0.0) and math.sqrt(d2) - inflated <= 0.0:
                        over = True
                gap = min(min(x - lo[r, 0], hi[r, 0] - x), min(y - lo[r, 1], hi[r, 1] - y)) - robot_radius
                bad[r] = over or gap <= 0.0
            for p in range(p_count):
                i = pi[p]
                j = pj[p]
                s0 = new[i, 0] - new[j, 0]
                s1 = new[i, 1] - new[j, 1]
                if s0 * s0 + s1 * s1 <= cc:
                    bad[i] = True
                    bad[j] = True
            any_bad = False
            for r in range(r0, r0 + n):
                if bad[r] and not stuck[r]:
                    any_bad = True
                    new[r, 0] = q[r, 0]
                    new[r, 1] = q[r, 1]
                    stuck[r] = True
                    collided[r] = True
            if not any_bad:
                break


@_jit
def observe_rows(
    q: np.ndarray,
    n: int,
    neighbours: np.ndarray,
    offset: np.ndarray,
    nvalid: np.ndarray,
    slot: np.ndarray,
    obstacles: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    pair_reach: float,
    k_robots: int,
    k_obstacles: int,
    sensing_range: float,
    active: float,
    d: float,
    robot_radius: float,
    goal_task: bool,
    tol2: float,
    starts: np.ndarray,
    scale: np.ndarray,
    obs: np.ndarray,
    gamma: np.ndarray,
    goal_pot: np.ndarray,
    success: np.ndarray,
) -> int:
    """The observations of every robot at ``q`` ``(R, 2)`` into ``obs`` ``(R, size)`` float32 (zeros), with
    ``gamma`` and the goal potential ``(R,)`` and the success of each copy ``(B,)``; a status code (:data:`OK`, or
    the first failure, which leaves the outputs partly written).

    ``neighbours`` ``(R, D)`` global rows, ``offset`` ``(R, D, 2)``, ``nvalid`` ``(R, D)``; ``slot`` ``(R, 2)`` the
    goal slots; ``obstacles`` ``(B, M, 3)`` each copy's discs (inflated by ``robot_radius`` here, as in
    :func:`move_rows`); ``lo``, ``hi`` ``(R, 2)`` the arena;
    ``starts``: the first column of the fields ``errors, neighbour_valid, robots, obstacles, walls, goal``
    (``goal``: -1 without one); ``scale`` ``(size,)`` the per-entry factor applied before the float32 rounding.
    """
    rows = q.shape[0]
    num_envs = rows // n
    deg = neighbours.shape[1]
    c_count = obstacles.shape[1]
    e_start, v_start, r_start, o_start, w_start, g_start = (
        starts[0],
        starts[1],
        starts[2],
        starts[3],
        starts[4],
        starts[5],
    )
    err2 = np.empty(deg)
    m = n * (n - 1) // 2
    pi = np.empty(m, dtype=np.int64)
    pj = np.empty(m, dtype=np.int64)
    key = np.empty(n)
    who = np.empty(n, dtype=np.int64)
    okey = np.empty(max(c_count, 1))
    ocol = np.empty(max(c_count, 1), dtype=np.int64)
    sr2 = sensing_range * sensing_range
    for b in range(num_envs):
        r0 = b * n
        worst = 0.0
        worst_goal = 0.0
        for r in range(r0, r0 + n):
            x = q[r, 0]
            y = q[r, 1]
            for s in range(deg):
                nb = neighbours[r, s]
                e0 = (x - q[nb, 0]) - offset[r, s, 0]
                e1 = (y - q[nb, 1]) - offset[r, s, 1]
                obs[r, e_start + 2 * s] = e0 * scale[e_start + 2 * s]
                obs[r, e_start + 2 * s + 1] = e1 * scale[e_start + 2 * s + 1]
                obs[r, v_start + s] = (1.0 if nvalid[r, s] else 0.0) * scale[v_start + s]
                err2[s] = e0 * e0 + e1 * e1
                worst = max(worst, err2[s])
            gamma[r] = 0.5 * _pairwise_sum(err2, deg)
            t0 = slot[r, 0] - x
            t1 = slot[r, 1] - y
            g2 = t0 * t0 + t1 * t1
            if goal_task:
                goal_pot[r] = 0.5 * g2
                worst_goal = max(worst_goal, g2)
                obs[r, g_start] = t0 * scale[g_start]
                obs[r, g_start + 1] = t1 * scale[g_start + 1]
            else:
                goal_pot[r] = 0.0
            # the K_o nearest obstacles whose surface is in range, nearest first (ties by slot)
            count = 0
            for c in range(c_count):
                ox, oy, d2, inflated = _disc(obstacles, b, c, x, y, robot_radius)
                surface = _surface_within(d2, inflated, sensing_range)
                if surface <= sensing_range:  # slots come in order: ties stay by slot
                    count = _insert_sorted(okey, ocol, count, surface, c)
            for rank in range(count):
                ox, oy, d2, inflated = _disc(obstacles, b, ocol[rank], x, y, robot_radius)
                if rank < k_obstacles:
                    col = o_start + 4 * rank
                    obs[r, col] = ox * scale[col]
                    obs[r, col + 1] = oy * scale[col + 1]
                    obs[r, col + 2] = inflated * scale[col + 2]
                    obs[r, col + 3] = scale[col + 3]
                elif d2 - inflated * inflated < d:
                    return OBSTACLE_OVERFLOW
            # the walls, straight across (a robot outside the arena is left to the numpy path)
            a0 = lo[r, 0] - x
            a1 = lo[r, 1] - y
            b0 = hi[r, 0] - x
            b1 = hi[r, 1] - y
            if a0 > 0.0 or a1 > 0.0 or b0 < 0.0 or b1 < 0.0:
                return OUTSIDE
            for wall, value, col in ((0, a0, 0), (1, b0, 3), (2, a1, 7), (3, b1, 10)):
                if abs(value) - robot_radius <= sensing_range:
                    obs[r, w_start + col] = value * scale[w_start + col]
                    flag = w_start + 3 * wall + 2
                    obs[r, flag] = scale[flag]
        if goal_task:
            success[b] = worst < tol2 and worst_goal < tol2
        else:
            success[b] = worst < tol2
        # the K nearest robots in range, nearest first (ties by row)
        p_count = copy_pairs(q, r0, n, pair_reach, pi, pj)
        for r in range(r0, r0 + n):
            count = 0
            for p in range(p_count):
                i = pi[p]
                j = pj[p]
                if i == r:
                    other = j
                elif j == r:
                    other = i
                else:
                    continue
                s0 = q[i, 0] - q[j, 0]
                s1 = q[i, 1] - q[j, 1]
                d2 = s0 * s0 + s1 * s1
                if d2 <= sr2:
                    count = _insert_sorted(key, who, count, d2, other)
            for rank in range(count):
                if rank >= k_robots:
                    if key[rank] < active:
                        return ROBOT_OVERFLOW
                    continue
                other = who[rank]
                col = r_start + 3 * rank
                obs[r, col] = (q[other, 0] - q[r, 0]) * scale[col]
                obs[r, col + 1] = (q[other, 1] - q[r, 1]) * scale[col + 1]
                obs[r, col + 2] = scale[col + 2]
    return OK
