"""Exact swept contact of moving robot discs with discs and walls, and the relative geometry it reads (numpy).

The batched twin of the pymunk world's swept query (:meth:`rantzer_envs.world.pymunk_world.World.sweep_static`);
``tests/test_world.py`` and ``tests/envs/test_nav_vector.py`` check that they agree. A disc pair's first
contact is :func:`first_contact` (the robot-robot contact of the formation env solves the same root).
Candidate arrays are **slot-major**, shape ``(C, B)`` (``C`` slots, ``B`` robots), so that reductions over
the discs are fast elementwise operations.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.kinematics import atanc, unicycle_motion

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


#: Relative slack of the candidate filter of :func:`sweep_fraction` (it only has to be conservative).
_CANDIDATE_SLACK = 1e-6
#: Absolute slack (squared length) of that filter, above the rounding of ``|m|^2 - R^2``.
_CANDIDATE_FLOOR = 1e-12


def first_contact(bp: FloatArray, a: FloatArray, c: FloatArray) -> tuple[Any, FloatArray]:
    """The first contact of disc pairs moving relative to each other: the pairs that meet and when.

    A pair at relative position ``m`` moving by ``v`` touches at the contact distance ``rho`` at the smallest
    root ``t`` of ``|m + t v|^2 = rho^2``: with ``a = |v|^2``, ``bp = -(m . v)`` (the approach) and
    ``c = |m|^2 - rho^2 > 0``, it is ``t = c / (sqrt(bp^2 - a c) + bp)`` (the cancellation-free root), a
    contact iff ``bp > 0`` (approaching) and ``bp^2 >= a c`` (grazing included).

    Parameters
    ----------
    bp, a, c : arrays, shape (P,)

    Returns
    -------
    hit : int array, shape (H,)
        The pairs that meet at some ``t >= 0``.
    t : array, shape (H,)
        Their contact times (not capped at 1).
    """
    disc = bp * bp - a * c
    hit = np.flatnonzero((bp > 0.0) & (disc >= 0.0))
    return hit, c[hit] / (np.sqrt(disc[hit]) + bp[hit])


def disc_contacts(
    alpha: FloatArray,
    envs: NDArray[np.intp],
    c: FloatArray,
    ox: FloatArray,
    oy: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    a: FloatArray,
) -> None:
    """Lower ``alpha`` ``(B,)`` in place to the first contact of candidate pairs (robot ``envs[j]``, a disc).

    Per pair: ``c = |m|^2 - R^2`` and the disc centre relative to the robot ``(ox, oy) = -m``; per robot:
    the motion ``(dx, dy)`` and ``a = |delta|^2`` (see :func:`sweep_fraction`).
    """
    hit, t = first_contact(ox * dx[envs] + oy * dy[envs], a[envs], c)
    if hit.size:
        np.minimum.at(alpha, envs[hit], t)


def wall_contacts(alpha: FloatArray, q: FloatArray, delta: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """``alpha`` ``(B,)`` lowered to where the robot centre, moving ``q -> q + delta``, meets the box
    ``[lo, hi]`` ``(B, 2)`` (the arena shrunk by the robot radius): ``t = (hi_x - x) / delta_x`` for
    ``delta_x > 0``, ``(lo_x - x) / delta_x`` for ``delta_x < 0``, and likewise in ``y``."""
    wall = np.where(delta > 0.0, hi, lo)
    wall -= q
    with np.errstate(over="ignore"):
        t = np.divide(wall, delta, out=np.full(q.shape, np.inf), where=delta != 0.0)
    return np.minimum(np.minimum(alpha, t[:, 0]), t[:, 1])


class Discs(NamedTuple):
    """Version 1: the candidate discs of ``B`` robots, slot-major ``(C, B)``: centres, inflated radii and
    their squares. Unused slots hold a far-away disc of radius 0 (:data:`~rantzer_envs.scenes.spatial.
    SENTINEL`), so no mask is needed: its surface is never within any range."""

    cx: FloatArray
    cy: FloatArray
    radius: FloatArray
    r2: FloatArray


class Geometry(NamedTuple):
    """Version 1: :class:`Discs` relative to the robots at ``q``, all ``(C, B)``: ``ox, oy = c_o - q``,
    ``d2 = |c_o - q|^2`` and the surface distance ``surface = |c_o - q| - R_o``.

    Computed once per position; the overlap test, the sensing and the next step's sweep all read it.
    """

    ox: FloatArray
    oy: FloatArray
    d2: FloatArray
    surface: FloatArray


def offsets(q: FloatArray, cx: FloatArray, cy: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Slot-major disc centres ``cx, cy`` ``(C, B)`` relative to robots at ``q`` ``(B, 2)``: ``ox, oy = c_o - q``
    and ``d2 = |c_o - q|^2``, all ``(C, B)``."""
    ox = cx - q[:, 0]
    oy = cy - q[:, 1]
    d2 = ox * ox
    d2 += oy * oy
    return ox, oy, d2


def geometry(q: FloatArray, discs: Discs) -> Geometry:
    """:class:`Geometry` of robots at ``q`` ``(B, 2)``."""
    ox, oy, d2 = offsets(q, discs.cx, discs.cy)
    surface = np.sqrt(d2)
    surface -= discs.radius
    return Geometry(ox, oy, d2, surface)


def update_geometry(geo: Geometry, q: FloatArray, discs: Discs, rows: NDArray[np.intp]) -> None:
    """Recompute ``geo`` in place for the robots ``rows`` (moved or reset), at ``q[rows]``."""
    part = geometry(q[rows], Discs(*(a[:, rows] for a in discs)))
    for whole, new in zip(geo, part):
        whole[:, rows] = new


def sweep_geometry(
    q: FloatArray, delta: FloatArray, geo: Geometry, discs: Discs, lo: FloatArray, hi: FloatArray, floor: float
) -> FloatArray:
    """:func:`sweep_fraction` from the :class:`Geometry` at ``q``: the same first-contact fractions ``(B,)``.

    Only pairs whose surface lies within the motion's length (``|m| - R <= L``, necessary for a contact;
    with a relative slack and the absolute ``floor`` above the rounding of ``surface``) are solved. ``lo``,
    ``hi`` ``(B, 2)``: the arena shrunk by the robot radius.
    """
    dx = delta[:, 0]
    dy = delta[:, 1]
    a = dx * dx + dy * dy
    reach = np.sqrt(a)
    reach *= 1.0 + _CANDIDATE_SLACK
    reach += floor
    n = q.shape[0]
    pairs = np.flatnonzero(geo.surface <= reach)  # slot-major flat indices: slot * B + env
    alpha = np.ones(n)
    if pairs.size:
        c = geo.d2.ravel()[pairs] - discs.r2.ravel()[pairs]
        disc_contacts(alpha, pairs % n, c, geo.ox.ravel()[pairs], geo.oy.ravel()[pairs], dx, dy, a)
    return wall_contacts(alpha, q, delta, lo, hi)


# -- the arc counterpart: a robot moving along the exact unicycle motion ----------------------------------------
#: The largest turn ``|omega| t`` of one piece of an arc sweep: the half-angle substitution below is one-to-one
#: on turns below ``pi``; a longer step is swept in pieces of at most this turn.
_ARC_PIECE_TURN = 0.5 * np.pi


def smallest_root(a: FloatArray, bp: FloatArray, c: FloatArray) -> FloatArray:
    """The smallest root ``s >= 0`` of ``a s^2 - 2 bp s + c = 0`` with ``c >= 0`` (``inf`` where none).

    The cancellation-free form of :func:`first_contact`: ``c / (sqrt(bp^2 - a c) + bp)`` where ``bp > 0``,
    else (``a < 0``: the roots have opposite signs) ``(bp - sqrt(bp^2 - a c)) / a``. Shapes broadcast.
    """
    disc = bp * bp - a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    near = (bp > 0.0) & (disc >= 0.0)
    far = ~near & (a < 0.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # a far root may overflow to inf
        return np.where(near, c / (root + bp), np.where(far, (bp - root) / a, np.inf))  # inf: neither


def _arc_time(s: FloatArray, omega: FloatArray) -> FloatArray:
    """The time ``t = (2 / omega) arctan(omega s / 2)`` of the half-angle parameter ``s = 2 tan(omega t / 2) /
    omega`` (``s = t`` on a straight line); ``inf`` stays ``inf``."""
    finite = np.isfinite(s)
    sf = np.where(finite, s, 0.0)
    return np.where(finite, sf * atanc(0.5 * omega * sf), np.inf)


def arc_contact_time(
    state: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    duration: float,
    centers: FloatArray,
    rho: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
) -> FloatArray:
    """The first time a robot holding ``(v, omega)`` from ``state`` touches a disc or the box, within
    ``duration`` (docs/theory.md, "Robots that cannot move sideways").

    Along the arc ``q(t)`` (:func:`rantzer_envs.core.kinematics.unicycle_motion`) the squared distance to a
    centre, with ``m = q - c_o``, ``e = e(theta)``, ``n = e_perp(theta)`` and the half-angle parameter
    ``s = 2 tan(omega t / 2) / omega``, is zero at the contact distance ``rho`` iff

    .. math:: (v^2 + \\omega v\\, m \\cdot n + \\omega^2 c / 4)\\, s^2 + 2 v\\, (m \\cdot e)\\, s + c = 0,
              \\quad c = |m|^2 - \\rho^2,

    a quadratic with no ``1 / omega`` (the straight line's ``|m + s v e|^2 = rho^2`` at ``omega = 0``); a
    wall at the signed distance ``h >= 0`` along the outward normal ``w`` is met at the root of
    ``(h omega^2 / 4 - v omega w.n / 2) s^2 - v (w.e) s + h = 0``. The smallest root ``s >= 0``
    (:func:`smallest_root`) is the exact first contact; steps turning more than ``pi / 2`` are swept in pieces.

    Parameters
    ----------
    state : array, shape (B, 3)
        ``(x, y, theta)`` at the start, outside every disc of radius ``rho``.
    v, omega : arrays, shape (B,)
        The held command.
    duration : float
        The step's length in time, ``> 0``.
    centers : array, shape (M, 2) or (B, M, 2)
        Disc centres.
    rho : array, shape (M,) or (B, M)
        Contact distances (disc radius plus robot radius); a far-away disc of radius 0 pads a row.
    lo, hi : arrays, shape (2,) or (B, 2)
        The box the robot centre stays in (the arena shrunk by the robot radius).

    Returns
    -------
    array, shape (B,)
        The first contact time in ``[0, duration]``; ``duration`` where there is none.
    """
    s0 = np.asarray(state, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    omega = np.asarray(omega, dtype=np.float64)
    n_rows = s0.shape[0]
    cen = np.broadcast_to(np.asarray(centers, dtype=np.float64), (n_rows, *np.shape(centers)[-2:]))
    rho2 = np.broadcast_to(np.asarray(rho, dtype=np.float64) ** 2, cen.shape[:2])
    lo_b = np.broadcast_to(np.asarray(lo, dtype=np.float64), (n_rows, 2))
    hi_b = np.broadcast_to(np.asarray(hi, dtype=np.float64), (n_rows, 2))
    turn = float(np.max(np.abs(omega), initial=0.0)) * duration
    pieces = max(1, int(np.ceil(turn / _ARC_PIECE_TURN)))
    piece = duration / pieces
    best = np.full(n_rows, np.inf)
    for k in range(pieces):
        s = unicycle_motion(s0, v, omega, k * piece) if k else s0
        ct, st = np.cos(s[:, 2]), np.sin(s[:, 2])
        mx = s[:, None, 0] - cen[..., 0]
        my = s[:, None, 1] - cen[..., 1]
        me = mx * ct[:, None] + my * st[:, None]
        mn = my * ct[:, None] - mx * st[:, None]
        c = np.maximum(mx * mx + my * my - rho2, 0.0)
        vb, wb = v[:, None], omega[:, None]
        root = smallest_root(vb * vb + wb * vb * mn + 0.25 * wb * wb * c, -vb * me, c)
        # the four walls: outward normals +x, -x, +y, -y and the centre's distance to each
        h = np.maximum(
            np.stack([hi_b[:, 0] - s[:, 0], s[:, 0] - lo_b[:, 0], hi_b[:, 1] - s[:, 1], s[:, 1] - lo_b[:, 1]], 1), 0.0
        )
        we = np.stack([ct, -ct, st, -st], axis=1)
        wn = np.stack([-st, st, ct, -ct], axis=1)
        wall = smallest_root(0.25 * h * wb * wb - 0.5 * vb * wb * wn, 0.5 * vb * we, h)
        t = _arc_time(np.minimum(root.min(axis=1, initial=np.inf), wall.min(axis=1)), omega)
        hit = np.isfinite(best) | (t > piece)
        best = np.where(hit, best, k * piece + t)
    return np.minimum(best, duration)


def sweep_arc_geometry(
    state: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    duration: float,
    geo: Geometry,
    discs: Discs,
    lo: FloatArray,
    hi: FloatArray,
    floor: float,
    trig: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """:func:`arc_contact_time` from the :class:`Geometry` at the rows' positions, as a fraction of
    ``duration`` ``(B,)`` (1: no contact): the batched env's arc counterpart of :func:`sweep_geometry`.

    Only pairs whose surface lies within the arc's length ``|v| duration`` are solved (necessary for a
    contact; the relative slack and the absolute ``floor`` as in :func:`sweep_geometry`). Rows turning by
    more than ``pi / 2`` in the step are swept by :func:`arc_contact_time` in pieces. ``trig``: the cosines
    and sines ``(B,)`` of the rows' headings when known (else computed).
    """
    return sweep_arc_columns(state[:, 0], state[:, 1], state[:, 2], v, omega, duration, geo, discs, lo, hi, floor, trig)


def sweep_arc_columns(
    x: FloatArray,
    y: FloatArray,
    theta: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    duration: float,
    geo: Geometry,
    discs: Discs,
    lo: FloatArray,
    hi: FloatArray,
    floor: float,
    trig: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """:func:`sweep_arc_geometry` of the states held as their columns ``x, y, theta`` ``(B,)`` (the batched
    env's positions and headings, no ``(B, 3)`` state built): the same fractions."""
    n = theta.shape[0]  # theta's cosine and sine only for the rows near a disc or a wall (elementwise: the same)
    reach = np.abs(v) * duration
    reach *= 1.0 + _CANDIDATE_SLACK
    reach += floor
    # (ndarray methods here: np.flatnonzero's and np.full's Python wrappers cost as much as a pass)
    pairs = (geo.surface <= reach).ravel().nonzero()[0]  # slot-major flat indices: slot * B + env
    best = np.empty(n)
    best.fill(np.inf)
    if 0 < pairs.size <= _FEW_DISC_PAIRS:  # a few pairs: on Python floats (the same IEEE operations, no calls)
        _few_disc_contacts(best, pairs, n, geo, discs, theta, trig, v, omega)
    elif pairs.size:
        envs = pairs % n
        ox, oy = geo.ox.ravel()[pairs], geo.oy.ravel()[pairs]  # c_o - q = -m
        ce, se = _trig_of(theta, trig, envs)
        ve, we = v[envs], omega[envs]
        me = -(ox * ce + oy * se)
        mn = ox * se - oy * ce
        c = np.maximum(geo.d2.ravel()[pairs] - discs.r2.ravel()[pairs], 0.0)
        root = smallest_root(ve * ve + we * ve * mn + 0.25 * we * we * c, -ve * me, c)
        np.minimum.at(best, envs, root)
    # the four walls (outward normals +x, -x, +y, -y), only the (row, wall) pairs within reach (as the discs:
    # a wall farther than the arc's length is not met within the step); ``h`` wall-major (4, B)
    h = np.empty((4, n))
    np.subtract(hi[:, 0], x, out=h[0])
    np.subtract(x, lo[:, 0], out=h[1])
    np.subtract(hi[:, 1], y, out=h[2])
    np.subtract(y, lo[:, 1], out=h[3])
    near = (h <= reach).ravel().nonzero()[0]  # wall * B + row
    if 0 < near.size <= _FEW_WALL_PAIRS:  # a few pairs: on Python floats (the same IEEE operations, no calls)
        _few_wall_contacts(best, near, n, h, theta, trig, v, omega)
    elif near.size:
        wall, rows = np.divmod(near, n)
        hn = np.maximum(h.ravel()[near], 0.0)
        cn, sn = _trig_of(theta, trig, rows)
        first = wall < 2
        we = np.where(first, cn, sn) * _WALL_E[wall]  # (c, -c, s, -s): a sign flip is exact
        wn = np.where(first, sn, cn) * _WALL_N[wall]  # (-s, s, c, -c)
        vb, wb = v[rows], omega[rows]
        np.minimum.at(best, rows, smallest_root(0.25 * hn * wb * wb - 0.5 * vb * wb * wn, 0.5 * vb * we, hn))
    alpha = np.empty(n)
    alpha.fill(1.0)
    hit = np.isfinite(best).nonzero()[0]
    if 0 < hit.size <= _FEW_HIT_ROWS:  # a few rows: the time on Python floats but for the arctangents
        _few_arc_times(alpha, hit, best, omega, duration)
    elif hit.size:
        sh = best[hit]  # finite: the time is sh atanc(omega sh / 2) (:func:`_arc_time`)
        alpha[hit] = np.minimum(sh * atanc(0.5 * omega[hit] * sh) / duration, 1.0)
    if (float(np.abs(omega).max()) if omega.size else 0.0) * duration <= _ARC_PIECE_TURN:  # (rounding: monotone)
        return alpha
    turning = np.flatnonzero(np.abs(omega) * duration > _ARC_PIECE_TURN)
    if turning.size:
        cen = np.stack([discs.cx[:, turning].T, discs.cy[:, turning].T], axis=-1)
        alpha[turning] = (
            arc_contact_time(
                np.stack((x[turning], y[turning], theta[turning]), axis=1),
                v[turning],
                omega[turning],
                duration,
                cen,
                discs.radius[:, turning].T,
                lo[turning],
                hi[turning],
            )
            / duration
        )
    return alpha


#: At most this many (row, wall) pairs are solved on Python floats (:func:`_few_wall_contacts`), and as many
#: (row, disc) pairs (:func:`_few_disc_contacts`) and colliding rows' arc times (:func:`_few_arc_times`).
_FEW_WALL_PAIRS = 16
_FEW_DISC_PAIRS = 16
_FEW_HIT_ROWS = 16


def _few_disc_contacts(
    best: FloatArray,
    pairs: NDArray[np.intp],
    n: int,
    geo: Geometry,
    discs: Discs,
    theta: FloatArray,
    trig: tuple[FloatArray, FloatArray] | None,
    v: FloatArray,
    omega: FloatArray,
) -> None:
    """The disc pairs ``pairs`` (``slot * n + row``) of :func:`sweep_arc_geometry` on Python floats: ``best``
    lowered in place to each pair's :func:`smallest_root` as ``np.minimum.at`` does (in the pairs' order; a NaN
    kept, an equal root taken), operation for operation the numpy expressions (the same roundings: a few
    pairs cost less than the numpy calls)."""
    flat = pairs.tolist()
    envs = [p % n for p in flat]
    cs, sn = _pair_trig(theta, trig, envs)
    for p, e, ce, se in zip(flat, envs, cs, sn):
        ox, oy = geo.ox.item(p), geo.oy.item(p)  # c_o - q = -m
        ve, we = v.item(e), omega.item(e)
        me = -(ox * ce + oy * se)
        mn = ox * se - oy * ce
        c = geo.d2.item(p) - discs.r2.item(p)
        if not (c > 0.0 or c != c):  # np.maximum(c, 0.0)
            c = 0.0
        t = _smallest_root_np(ve * ve + we * ve * mn + 0.25 * we * we * c, -ve * me, c)
        cur = best.item(e)
        if cur == cur and not cur < t:  # np.minimum(cur, t): t unless cur is smaller or NaN
            best[e] = t


def _pair_trig(
    theta: FloatArray, trig: tuple[FloatArray, FloatArray] | None, rows: list[int]
) -> tuple[list[float], list[float]]:
    """:func:`_trig_of` of a few ``rows`` as Python floats (looked up one by one when known)."""
    if trig is None:
        cs, sn = _trig_of(theta, None, np.array(rows, dtype=np.intp))
        return cs.tolist(), sn.tolist()
    return [trig[0].item(r) for r in rows], [trig[1].item(r) for r in rows]


def _few_arc_times(
    alpha: FloatArray, hit: NDArray[np.intp], best: FloatArray, omega: FloatArray, duration: float
) -> None:
    """``alpha[hit] = min(s atanc(omega s / 2) / duration, 1)`` of :func:`sweep_arc_geometry` for the rows
    ``hit`` of finite ``best = s``, on Python floats but for ``np.arctan`` (one call, on the same array as
    there): :func:`~rantzer_envs.core.kinematics.atanc`, ``np.minimum`` (NaN kept), operation for operation."""
    rows = hit.tolist()
    sh = [best.item(i) for i in rows]
    z = [0.5 * omega.item(i) * s for i, s in zip(rows, sh)]
    for i, s, zi, at in zip(rows, sh, z, np.arctan(np.array(z)).tolist()):
        t = s * (at / zi if zi != 0.0 else 1.0) / duration
        alpha[i] = t if t < 1.0 or t != t else 1.0


def _smallest_root_np(a: float, bp: float, c: float) -> float:
    """:func:`smallest_root` of one quadratic on Python floats, its numpy expressions step for step (the
    same value, NaN and signed zeros included)."""
    disc = bp * bp - a * c
    root = math.sqrt(disc) if disc > 0.0 else (0.0 if disc <= 0.0 else math.nan)
    if bp > 0.0 and disc >= 0.0:
        return c / (root + bp)
    if a < 0.0:
        return (bp - root) / a
    return math.inf


def _few_wall_contacts(
    best: FloatArray,
    near: NDArray[np.intp],
    n: int,
    h: FloatArray,
    theta: FloatArray,
    trig: tuple[FloatArray, FloatArray] | None,
    v: FloatArray,
    omega: FloatArray,
) -> None:
    """The wall pairs ``near`` (``wall * n + row``) of :func:`sweep_arc_geometry` on Python floats: ``best``
    lowered in place to each pair's :func:`smallest_root`, operation for operation the numpy expressions (the
    same roundings: a few pairs cost less than the numpy calls)."""
    flat = near.tolist()
    rows = [f % n for f in flat]
    cs, sn = _pair_trig(theta, trig, rows)
    for f, r, c, s in zip(flat, rows, cs, sn):
        w = f // n
        hh, vb, wb = max(h.item(f), 0.0), v.item(r), omega.item(r)
        we = (c, -c, s, -s)[w]
        wn = (-s, s, c, -c)[w]
        a = 0.25 * hh * wb * wb - 0.5 * vb * wb * wn
        bp = 0.5 * vb * we
        disc = bp * bp - a * hh
        root = math.sqrt(disc) if disc > 0.0 else (0.0 if disc <= 0.0 else math.nan)
        if bp > 0.0 and disc >= 0.0:
            t = hh / (root + bp)
        elif a < 0.0:
            t = (bp - root) / a
        else:
            continue
        if t < best[r] or t != t:
            best[r] = t


#: The signs of the walls' outward normals ``w`` against ``e(theta)`` and ``n(theta)``: ``w . e`` is
#: ``(c, -c, s, -s)`` and ``w . n`` ``(-s, s, c, -c)`` for the walls ``+x, -x, +y, -y``.
_WALL_E = np.array([1.0, -1.0, 1.0, -1.0])
_WALL_N = np.array([-1.0, 1.0, 1.0, -1.0])


def _trig_of(
    theta: FloatArray, trig: tuple[FloatArray, FloatArray] | None, rows: NDArray[np.intp]
) -> tuple[FloatArray, FloatArray]:
    """The cosines and sines of the headings of ``rows``: given (``trig``), else computed."""
    if trig is None:
        th = theta[rows]
        return np.cos(th), np.sin(th)
    return trig[0][rows], trig[1][rows]


def _smallest_root_xy(a: float, bp: float, c: float) -> float:
    """:func:`smallest_root` of one quadratic on Python floats."""
    disc = bp * bp - a * c
    root = math.sqrt(disc) if disc > 0.0 else 0.0
    if bp > 0.0 and disc >= 0.0:
        den = root + bp
        return c / den if c < den * 1e300 else math.inf  # a far root (subnormal approach) is none
    if a < 0.0:
        return (bp - root) / a
    return math.inf


def arc_contact_time_xy(
    x: float,
    y: float,
    theta: float,
    v: float,
    omega: float,
    duration: float,
    discs: list[tuple[float, float, float]],
    lo: tuple[float, float],
    hi: tuple[float, float],
    trig: tuple[float, float] | None = None,
) -> float:
    """:func:`arc_contact_time` of one robot on Python floats (the single env's twin, equal to rounding):
    ``discs`` ``(cx, cy, rho)``, the box ``lo, hi``; ``trig``: ``(cos theta, sin theta)`` when known. A step
    turning more than ``pi / 2`` is handed to :func:`arc_contact_time`."""
    if abs(omega) * duration > _ARC_PIECE_TURN:
        cen = np.array([(cx, cy) for cx, cy, _ in discs], dtype=np.float64).reshape(-1, 2)
        rho = np.array([r for _, _, r in discs], dtype=np.float64)
        state = np.array([[x, y, theta]])
        return float(
            arc_contact_time(state, np.array([v]), np.array([omega]), duration, cen, rho, np.array(lo), np.array(hi))[0]
        )
    ct, st = (math.cos(theta), math.sin(theta)) if trig is None else trig
    vv, ww, wq = v * v, omega * v, 0.25 * omega * omega
    best = math.inf
    for cx, cy, r in discs:
        mx, my = x - cx, y - cy
        c = max(mx * mx + my * my - r * r, 0.0)
        s = _smallest_root_xy(vv + ww * (my * ct - mx * st) + wq * c, -v * (mx * ct + my * st), c)
        best = min(best, s)
    for h, we, wn in (
        (hi[0] - x, ct, -st),
        (x - lo[0], -ct, st),
        (hi[1] - y, st, ct),
        (y - lo[1], -st, -ct),
    ):
        h = max(h, 0.0)
        best = min(best, _smallest_root_xy(wq * h - 0.5 * ww * wn, 0.5 * v * we, h))
    if best == math.inf:
        return duration
    z = 0.5 * omega * best
    t = best * (math.atan(z) / z if z != 0.0 else 1.0)
    return min(t, duration)
