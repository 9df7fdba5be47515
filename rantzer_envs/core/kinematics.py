"""Robots that cannot move sideways: the unicycle and the differential drive, and their exact motion (numpy).

docs/theory.md, "Robots that cannot move sideways". The state is ``(x, y, theta)``; the command is the forward
speed ``v`` and the turn rate ``omega``, an action being ``(v, omega)`` in units of ``(v_max, omega_max)``
(:class:`Kinematics`). A differential drive commands its two wheel speeds ``(v_l, v_r)`` in units of
``v_max``; with the wheel base ``b`` it is the unicycle ``v = (v_r + v_l) / 2``, ``omega = (v_r - v_l) / b``
(:func:`diff_drive_to_unicycle`). A command held for ``t`` moves the robot along an arc, exactly
(:func:`unicycle_motion`): the chord of the arc has the direction ``theta + omega t / 2`` and the length
``v t sinc(omega t / 2)``, which has no ``1 / omega`` and is exact in the straight-line limit ``omega -> 0``;
:func:`unicycle_motion_trig` carries the heading's cosine and sine from step to step by the angle-addition
formulas (one sine and one cosine per step, of half the turn).
All functions are vectorised over leading axes and never mutate their inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.validation import as_real

FloatArray = NDArray[np.float64]

#: The kinematics models of a robot: ``q' = u`` (the paper's), the unicycle, and the differential drive.
KINEMATICS: tuple[str, ...] = ("holonomic", "unicycle", "diff_drive")


def sinc(z: ArrayLike) -> FloatArray:
    """``sin(z) / z`` (1 at ``z = 0``), elementwise, to full relative precision for small ``z``."""
    za = np.asarray(z, dtype=np.float64)
    zero = za == 0.0
    if not zero.any():
        return np.sin(za) / za
    safe = np.where(zero, 1.0, za)
    return np.where(zero, 1.0, np.sin(safe) / safe)


def atanc(z: ArrayLike) -> FloatArray:
    """``arctan(z) / z`` (1 at ``z = 0``), elementwise, to full relative precision for small ``z``."""
    za = np.asarray(z, dtype=np.float64)
    if za.all():
        return np.arctan(za) / za
    safe = np.where(za == 0.0, 1.0, za)
    return np.where(za == 0.0, 1.0, np.arctan(safe) / safe)


def wrap_angle(theta: ArrayLike) -> FloatArray:
    """``theta`` wrapped into ``[-pi, pi)``: ``(theta + pi) % (2 pi) - pi``, the remainder taken only where
    ``theta + pi`` is not in ``(0, 2 pi)`` already (there it is exact: the same values, fewer passes)."""
    y = np.asarray(theta, dtype=np.float64) + np.pi
    if not y.ndim:
        return y % _TAU - np.pi
    out = (~((y > 0.0) & (y < _TAU))).ravel().nonzero()[0]  # NaN included (np.flatnonzero, without its wrapper)
    if out.size:
        y[out] %= _TAU
    y -= np.pi
    return y


_TAU = 2.0 * np.pi


def heading(theta: ArrayLike) -> FloatArray:
    """The heading ``e(theta) = (cos theta, sin theta)``, shape ``(..., 2)``; ``e_perp = (-sin, cos)`` is
    ``heading(theta + pi / 2)``."""
    th = np.asarray(theta, dtype=np.float64)
    return np.stack([np.cos(th), np.sin(th)], axis=-1)


def rotate(c: ArrayLike, s: ArrayLike, dx: ArrayLike, dy: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Offsets ``(dx, dy)`` in the frame of headings of cosines ``c`` and sines ``s`` (broadcasting), in
    float64: ``(c dx + s dy, c dy - s dx)``."""
    x = np.multiply(c, dx, dtype=np.float64)
    x += np.multiply(s, dy, dtype=np.float64)
    y = np.multiply(c, dy, dtype=np.float64)
    y -= np.multiply(s, dx, dtype=np.float64)
    return x, y


def unicycle_motion(state: ArrayLike, v: ArrayLike, omega: ArrayLike, t: ArrayLike) -> FloatArray:
    """The exact state after holding ``(v, omega)`` for the time ``t``.

    .. math:: \\theta(t) = \\theta + \\omega t, \\quad
              q(t) = q + v t \\, \\mathrm{sinc}(\\omega t / 2) \\, e(\\theta + \\omega t / 2)

    (the arc of radius ``v / omega``; the straight segment ``q + v t e(theta)`` at ``omega = 0``, continuously).
    The chord's direction is ``e(theta)`` turned by ``omega t / 2`` (:func:`unicycle_motion_trig`).

    Parameters
    ----------
    state : array, shape (..., 3)
        ``(x, y, theta)``.
    v, omega, t : arrays broadcasting to shape (...)
        Forward speed, turn rate and duration.

    Returns
    -------
    array, shape (..., 3)
        ``(x(t), y(t), theta + omega t)``; the angle is not wrapped (:func:`wrap_angle`).
    """
    s = np.asarray(state, dtype=np.float64)
    return _arc(s, np.cos(s[..., 2]), np.sin(s[..., 2]), v, omega, t)[0]


def unicycle_motion_trig(
    state: ArrayLike, c: ArrayLike, s: ArrayLike, v: ArrayLike, omega: ArrayLike, t: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`unicycle_motion` from the heading's cosine ``c`` and sine ``s`` (``(cos theta, sin theta)`` of
    ``state``'s ``theta``, known), and the new heading's cosine and sine: no sine or cosine of ``theta``.

    With ``(c_h, s_h) = (cos, sin)(omega t / 2)``, the angle-addition formulas give the chord's direction
    ``e(theta + omega t / 2) = (c c_h - s s_h, s c_h + c s_h)`` and the new heading's ``e(theta + omega t)``
    as that direction turned by ``omega t / 2`` again, divided by its norm (1 up to rounding: the rounding of
    a heading carried from step to step does not grow). The state's angle is ``theta + omega t`` as in
    :func:`unicycle_motion` (not wrapped).

    Returns
    -------
    state : array, shape (..., 3)
    c, s : arrays, shape (...)
        ``(cos, sin)(theta + omega t)``.
    """
    return _arc(np.asarray(state, dtype=np.float64), c, s, v, omega, t, turned=True)


def _arc(
    s: FloatArray, c: ArrayLike, sn: ArrayLike, v: ArrayLike, omega: ArrayLike, t: ArrayLike, turned: bool = False
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The arc of states ``s`` ``(..., 3)`` (``turned``: with the new heading's cosine and sine, else empty
    arrays)."""
    turn, ch, sh, chord, dc, ds = _chord(c, sn, v, omega, t)
    shape = s.shape if s.shape[:-1] == dc.shape else np.broadcast_shapes(s.shape, (*dc.shape, 3))
    out = np.empty(shape)
    _move(s[..., 0], s[..., 1], s[..., 2], turn, chord, dc, ds, (out[..., 0], out[..., 1], out[..., 2]))
    if not turned:
        return out, _EMPTY, _EMPTY
    return (out, *_turned(dc, ds, ch, sh))


def unicycle_motion_trig_cols(
    x: FloatArray,
    y: FloatArray,
    theta: FloatArray,
    c: FloatArray,
    s: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    t: FloatArray,
    out: tuple[FloatArray, FloatArray, FloatArray | None] | None = None,
    trig_out: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`unicycle_motion_trig` of states held as their columns ``x, y, theta`` (arrays ``(B,)``): ``(x, y,
    theta, c, s)`` after the arc, the same values. ``out``: arrays to write ``x, y, theta`` into (None: a new
    array), ``trig_out`` the new cosines and sines (they may be ``c`` and ``s`` themselves, read before)."""
    turn, ch, sh, chord, dc, ds = _chord(c, s, v, omega, t)
    ox, oy, oth = (np.empty(dc.shape), np.empty(dc.shape), None) if out is None else out
    if oth is None:
        oth = np.empty(dc.shape)
    _move(x, y, theta, turn, chord, dc, ds, (ox, oy, oth))
    nc, ns = _turned(dc, ds, ch, sh, trig_out)
    return ox, oy, oth, nc, ns


def _chord(
    c: ArrayLike, sn: ArrayLike, v: ArrayLike, omega: ArrayLike, t: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The one copy of the arc's chord: the turn ``omega t``, ``(cos, sin)(omega t / 2)``, the chord's length
    ``v t sinc(omega t / 2)`` and its direction ``e(theta + omega t / 2)`` from ``(c, sn) = e(theta)``."""
    ct = np.asarray(c, dtype=np.float64)
    st = np.asarray(sn, dtype=np.float64)
    tt = np.asarray(t, dtype=np.float64)
    turn = np.asarray(omega, dtype=np.float64) * tt
    half = 0.5 * turn
    ch, sh = np.cos(half), np.sin(half)
    chord = np.asarray(v, dtype=np.float64) * tt
    if np.count_nonzero(half) == half.size:  # sinc(half) = sh / half, 1 at 0
        chord *= sh / half
    else:
        zero = half == 0.0
        chord = chord * np.where(zero, 1.0, sh / np.where(zero, 1.0, half))
    dc = ct * ch  # e(theta + half)
    dc -= st * sh
    ds = st * ch
    ds += ct * sh
    return turn, ch, sh, chord, dc, ds


def _move(
    x: ArrayLike,
    y: ArrayLike,
    theta: ArrayLike,
    turn: FloatArray,
    chord: FloatArray,
    dc: FloatArray,
    ds: FloatArray,
    out: tuple[FloatArray, FloatArray, FloatArray],
) -> None:
    """The one copy of the state's move along the chord: ``(x + chord dc, y + chord ds, theta + turn)``."""
    np.add(x, chord * dc, out=out[0])
    np.add(y, chord * ds, out=out[1])
    np.add(theta, turn, out=out[2])


def _turned(
    dc: FloatArray, ds: FloatArray, ch: FloatArray, sh: FloatArray, out: tuple[FloatArray, FloatArray] | None = None
) -> tuple[FloatArray, FloatArray]:
    """The one copy of the new heading ``e(theta + omega t)``: the chord's direction turned by ``omega t / 2``
    again, renormalised (written into ``out`` when given)."""
    if out is None:
        nc = dc * ch
        ns = ds * ch
    else:
        nc = np.multiply(dc, ch, out=out[0])
        ns = np.multiply(ds, ch, out=out[1])
    nc -= ds * sh
    ns += dc * sh
    inv = nc * nc
    inv += ns * ns
    np.sqrt(inv, out=inv)
    np.divide(1.0, inv, out=inv)
    nc *= inv
    ns *= inv
    return nc, ns


_EMPTY = np.empty(0)


def unicycle_motion_xy(
    x: float, y: float, theta: float, v: float, omega: float, t: float
) -> tuple[float, float, float]:
    """:func:`unicycle_motion` of one robot on Python floats (the single env's twin, equal to rounding)."""
    return unicycle_motion_trig_xy(x, y, theta, math.cos(theta), math.sin(theta), v, omega, t)[:3]


def unicycle_motion_trig_xy(
    x: float, y: float, theta: float, c: float, s: float, v: float, omega: float, t: float
) -> tuple[float, float, float, float, float]:
    """:func:`unicycle_motion_trig` of one robot on Python floats: ``(x, y, theta, c, s)`` after the arc."""
    half = 0.5 * (omega * t)
    ch = _cos(half)
    sh = _sin(half)
    chord = v * t * (sh / half) if half != 0.0 else v * t  # sinc(half) = 1 at 0
    dc = c * ch - s * sh
    ds = s * ch + c * sh
    nc = dc * ch - ds * sh
    ns = ds * ch + dc * sh
    inv = 1.0 / _sqrt(nc * nc + ns * ns)
    return x + chord * dc, y + chord * ds, theta + omega * t, nc * inv, ns * inv


_cos, _sin, _sqrt = math.cos, math.sin, math.sqrt  # one robot's step: no attribute look-ups


def diff_drive_to_unicycle(left: ArrayLike, right: ArrayLike, wheel_base: float) -> tuple[FloatArray, FloatArray]:
    """Wheel speeds ``(v_l, v_r)`` (length / time) of a differential drive -> the unicycle's ``(v, omega)``:
    ``v = (v_r + v_l) / 2``, ``omega = (v_r - v_l) / b`` (``b = wheel_base > 0``)."""
    b = as_real(wheel_base, "wheel_base", minimum=0.0, strict=True)
    vl = np.asarray(left, dtype=np.float64)
    vr = np.asarray(right, dtype=np.float64)
    return 0.5 * (vr + vl), (vr - vl) / b


def offset_point(state: ArrayLike, offset: float) -> FloatArray:
    """The point ``p = q + l e(theta)`` at the distance ``l = offset`` ahead of the robot, shape ``(..., 2)``."""
    s = np.asarray(state, dtype=np.float64)
    return s[..., :2] + offset * heading(s[..., 2])


def offset_point_command(theta: ArrayLike, u: ArrayLike, offset: float) -> tuple[FloatArray, FloatArray]:
    """Feedback linearisation: the ``(v, omega)`` that move the offset point with ``p' = u`` exactly,
    ``v = e(theta) . u``, ``omega = e_perp(theta) . u / l`` (``theta`` shape ``(...)``, ``u`` ``(..., 2)``)."""
    lo = as_real(offset, "offset", minimum=0.0, strict=True)
    e = heading(theta)
    ua = np.asarray(u, dtype=np.float64)
    v = e[..., 0] * ua[..., 0] + e[..., 1] * ua[..., 1]
    omega = (e[..., 0] * ua[..., 1] - e[..., 1] * ua[..., 0]) / lo
    return v, omega


def offset_point_hold(displacement: ArrayLike, offset: float, dt: float) -> tuple[FloatArray, FloatArray]:
    """The held ``(v, omega)`` that move the offset point by exactly ``displacement`` over ``dt``.

    In the robot's frame (``p = (l, 0)``, ``displacement = s`` ``(..., 2)``), the arc that turns by
    ``phi = 2 atan2(s_y, s_x + 2 l)`` carries ``p`` to ``p + s``: ``omega = phi / dt`` and ``v dt`` is the
    arc length of the centre's chord ``s + l (1 - cos phi, -sin phi)``, of direction ``phi / 2``
    (docs/theory.md, "Robots that cannot move sideways"). For small ``s`` it is the feedback linearisation
    ``v = s_x / dt``, ``omega = s_y / (l dt)``. Needs ``s != (-2 l, 0)``.
    """
    lo = as_real(offset, "offset", minimum=0.0, strict=True)
    step = as_real(dt, "dt", minimum=0.0, strict=True)
    sa = np.asarray(displacement, dtype=np.float64)
    turn = 2.0 * np.arctan2(sa[..., 1], sa[..., 0] + 2.0 * lo)
    cx = sa[..., 0] + lo * (1.0 - np.cos(turn))
    cy = sa[..., 1] - lo * np.sin(turn)
    half = 0.5 * turn
    chord = cx * np.cos(half) + cy * np.sin(half)
    return chord / (step * sinc(half)), turn / step


@dataclass(frozen=True)
class Kinematics:
    """Version 1: a robot's kinematics model and its command limits.

    Parameters
    ----------
    kind : {"holonomic", "unicycle", "diff_drive"}
        ``"holonomic"``: ``q' = u``, the action a velocity in units of ``v_max``. ``"unicycle"``: the action
        ``(v, omega)`` in units of ``(v_max, omega_max)``. ``"diff_drive"``: the action the wheel speeds
        ``(v_l, v_r)`` in units of ``v_max`` (so ``|omega| <= 2 v_max / wheel_base``; ``omega_max`` unused).
    v_max : float
        Speed limit (length / time), ``> 0``.
    omega_max : float
        Turn-rate limit (rad / time), ``> 0``.
    forward_only : bool
        Restrict the forward speed to ``v >= 0`` (the action's ``v`` clipped to ``[0, 1]``).
    accel_max, alpha_max : float or None
        Limits of ``|dv/dt|`` and ``|d omega / dt|`` (``> 0``); None: unlimited.
    wheel_base : float
        Distance between the wheels of a differential drive, ``> 0``.
    """

    kind: str = "unicycle"
    v_max: float = 1.0
    omega_max: float = 1.0
    forward_only: bool = False
    accel_max: float | None = None
    alpha_max: float | None = None
    wheel_base: float = 0.5

    def __post_init__(self) -> None:
        if self.kind not in KINEMATICS:
            raise ValueError(f"kinematics={self.kind!r}: must be one of {KINEMATICS}")
        set_ = object.__setattr__
        set_(self, "v_max", as_real(self.v_max, "v_max", minimum=0.0, strict=True))
        set_(self, "omega_max", as_real(self.omega_max, "omega_max", minimum=0.0, strict=True))
        set_(self, "wheel_base", as_real(self.wheel_base, "wheel_base", minimum=0.0, strict=True))
        if not isinstance(self.forward_only, (bool, np.bool_)):
            raise ValueError(f"forward_only={self.forward_only!r}: must be a bool")
        for name in ("accel_max", "alpha_max"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, as_real(value, name, minimum=0.0, strict=True))

    @classmethod
    def of_limits(cls, kind: str, limits: Any) -> Kinematics:
        """The model ``kind`` with the limits of ``limits``, an env config (its ``v_max``, ``omega_max``,
        ``forward_only``, ``accel_max``, ``alpha_max`` and ``wheel_base``)."""
        names = ("v_max", "omega_max", "forward_only", "accel_max", "alpha_max", "wheel_base")
        return cls(kind, **{name: getattr(limits, name) for name in names})

    def command_xy(
        self, a0: float, a1: float, previous: tuple[float, float] | None = None, dt: float = 1.0
    ) -> tuple[float, float]:
        """:meth:`command` of one finite action on Python floats (the single env's twin, equal to it)."""
        # clipped to [-1, 1] (as min(1, max(-1, a)); conditionals cost half the two calls)
        a0 = 1.0 if a0 > 1.0 else (-1.0 if a0 < -1.0 else a0)
        a1 = 1.0 if a1 > 1.0 else (-1.0 if a1 < -1.0 else a1)
        if self.kind == "diff_drive":
            left, right = a0 * self.v_max, a1 * self.v_max
            v, omega = 0.5 * (right + left), (right - left) / self.wheel_base
            if self.forward_only:
                v = max(v, 0.0)
        elif self.kind == "unicycle":
            v = (max(a0, 0.0) if self.forward_only else a0) * self.v_max
            omega = a1 * self.omega_max
        else:
            raise ValueError("kinematics='holonomic': the action is a velocity, not a (v, omega) command")
        if previous is not None:
            if self.accel_max is not None:
                dv = self.accel_max * dt
                v = min(previous[0] + dv, max(previous[0] - dv, v))
            if self.alpha_max is not None:
                dw = self.alpha_max * dt
                omega = min(previous[1] + dw, max(previous[1] - dw, omega))
        return v, omega

    def command(
        self, action: ArrayLike, previous: tuple[ArrayLike, ArrayLike] | None = None, dt: float = 1.0
    ) -> tuple[FloatArray, FloatArray]:
        """The ``(v, omega)`` of actions ``(..., 2)`` (a unicycle or a differential drive), each ``(...)``.

        The action is clipped to its box (``[-1, 1]^2``; ``v`` to ``[0, 1]`` with ``forward_only``) and
        scaled; NaN raises. With acceleration limits and the ``previous`` command ``(v, omega)``, the change
        over the period ``dt`` is clipped to ``accel_max dt`` and ``alpha_max dt``.
        """
        if self.kind == "holonomic":
            raise ValueError("kinematics='holonomic': the action is a velocity, not a (v, omega) command")
        a = np.asarray(action, dtype=np.float64)
        if a.shape[-1:] != (2,):
            raise ValueError(f"action: must have shape (..., 2), got {a.shape}")
        if np.isnan(a).any():
            raise ValueError("action: must not contain NaN")
        a = np.clip(a, -1.0, 1.0)
        if self.kind == "diff_drive":
            v, omega = diff_drive_to_unicycle(a[..., 0] * self.v_max, a[..., 1] * self.v_max, self.wheel_base)
            if self.forward_only:
                v = np.maximum(v, 0.0)
        else:
            v = (np.maximum(a[..., 0], 0.0) if self.forward_only else a[..., 0]) * self.v_max
            omega = a[..., 1] * self.omega_max
        if previous is not None:
            step = as_real(dt, "dt", minimum=0.0, strict=True)
            if self.accel_max is not None:
                pv = np.asarray(previous[0], dtype=np.float64)
                v = np.clip(v, pv - self.accel_max * step, pv + self.accel_max * step)
            if self.alpha_max is not None:
                pw = np.asarray(previous[1], dtype=np.float64)
                omega = np.clip(omega, pw - self.alpha_max * step, pw + self.alpha_max * step)
        return v, omega
