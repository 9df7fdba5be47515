"""Batched gradient flow ``q' = -grad phi`` for many initial conditions at once.

Each step is *linearly implicit* when a Hessian is given (``(I + h H_+) dq = -h grad phi`` with the
negative eigenvalues of ``H`` clipped to zero, so minima are approached like Newton's method and stiff
obstacle boundaries do not make the step chatter) and explicit otherwise; either way the step length
is capped at ``max_speed * dt`` (norm saturation keeps the direction). A step that would leave free
space is halved until it does not. Starts stop independently on convergence or stall. A convex constraint
set (a box: the arena walls) can be imposed by projecting each step onto it (the projected flow).

:func:`sampled_flow_displacement` applies the same step to the navigation flow in a robot's own frame:
the displacement over one control period that a sampled-data controller commands.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.core.navigation import local_betas, local_grad_hess_phi, local_grad_phi
from rantzer_envs.core.profile import FloatArray, RepulsiveProfile
from rantzer_envs.validation import is_int

StateFn = Callable[[FloatArray], FloatArray]
MaskFn = Callable[[FloatArray], NDArray[np.bool_]]
#: ``(rows, old, new, hess) -> (len(rows),)`` True where a start's step ``old -> new`` joined another start's
#: track (``hess``: the Hessian at ``old``, None without one)
AbsorbFn = Callable[[NDArray[np.intp], FloatArray, FloatArray, "FloatArray | None"], NDArray[np.bool_]]


class FlowOutcome(IntEnum):
    """How one start of :func:`integrate_flow` ended."""

    CONVERGED = 0
    STALLED = 1
    UNFINISHED = 2
    #: stopped on the track of another start (``absorb_fn`` of :func:`integrate_flow`): shares its fate
    MERGED = 3


@dataclass(frozen=True)
class FlowResult:
    """Result of :func:`integrate_flow` for ``B`` starts.

    Attributes
    ----------
    final : ndarray, shape (B, ...)
        Final states.
    outcome : ndarray of int, shape (B,)
        :class:`FlowOutcome` codes.
    steps : ndarray of int, shape (B,)
        Steps taken until the start stopped.
    path_length : ndarray, shape (B,)
        Length of the travelled path.
    trajectory : ndarray, shape (T, B, ...), optional
        States every ``record_every`` steps (starts that stopped keep their final state); None unless
        recording was asked for.
    """

    final: FloatArray
    outcome: NDArray[np.int64]
    steps: NDArray[np.int64]
    path_length: FloatArray
    trajectory: FloatArray | None = None

    @property
    def converged(self) -> NDArray[np.bool_]:
        """Mask of the starts that reached the goal set, shape ``(B,)``."""
        return self.outcome == FlowOutcome.CONVERGED


def _row_norms(v: FloatArray) -> FloatArray:
    """``np.linalg.norm(v, axis=1)`` of ``(B, n)``; for ``n = 2`` the same arithmetic, ``sqrt(x x + y y)``, without
    numpy's reduction over a length-2 axis (the same numbers, cheaper)."""
    if v.shape[1] == 2:
        x, y = v[:, 0], v[:, 1]
        return np.asarray(np.sqrt(x * x + y * y), dtype=np.float64)
    return np.asarray(np.linalg.norm(v, axis=1), dtype=np.float64)


def _implicit_direction(grad: FloatArray, hess: FloatArray, dt: float) -> FloatArray:
    """``-(I + dt H_+)^{-1} grad`` for ``grad (B, n)``, ``hess (B, n, n)``."""
    w, v = np.linalg.eigh(hess)
    w = np.maximum(w, 0.0)
    coords = np.einsum("bji,bj->bi", v, grad) / (1.0 + dt * w)
    return -np.einsum("bij,bj->bi", v, coords)


def _eigen_2x2(hess: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Eigenvalues ``lo <= hi`` ``(B,)`` of symmetric ``hess (B, 2, 2)`` and the unit eigenvector ``(x, y)`` of
    ``hi`` (that of ``lo`` is ``(-y, x)``), in closed form.

    As LAPACK's ``dlaev2``: the eigenvalue of larger magnitude is ``(a + c -+ hypot(a - c, 2 b)) / 2`` (the
    sign of ``a + c``, no cancellation) and the other one ``det / that``, written
    ``(a_max / w) a_min - (b / w) b``, accurate even when the two differ by many orders of magnitude. With
    ``h = (a - c) / 2`` and ``r = hypot(h, b)``, the eigenvector of ``hi`` is ``(r + h, b)`` for ``h >= 0`` and
    ``(b, r - h)`` otherwise (the larger component is ``r + |h|``, so neither cancels); ``(1, 0)`` for a
    multiple of ``I``.
    """
    a, b, c = hess[:, 0, 0], hess[:, 0, 1], hess[:, 1, 1]
    total = a + c
    rt = np.hypot(a - c, 2.0 * b)
    big = 0.5 * np.where(total < 0, total - rt, total + rt)
    a_max = np.where(np.abs(a) > np.abs(c), a, c)
    a_min = np.where(np.abs(a) > np.abs(c), c, a)
    with np.errstate(invalid="ignore", divide="ignore"):
        other = np.where(big != 0, (a_max / big) * a_min - (b / big) * b, 0.0)
    other = np.where(total == 0, -0.5 * rt, other)
    big = np.where(total == 0, 0.5 * rt, big)
    lo, hi = np.minimum(big, other), np.maximum(big, other)
    half = 0.5 * (a - c)
    r = np.hypot(half, b)
    lead = r + np.abs(half)
    up = half >= 0
    x = np.where(up, lead, b)
    y = np.where(up, b, lead)
    n = np.hypot(x, y)
    flat = n == 0
    inv = 1.0 / np.where(flat, 1.0, n)
    return lo, hi, np.where(flat, 1.0, x * inv), y * inv


def eigh_2x2(hess: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """:func:`numpy.linalg.eigh` of symmetric ``(B, 2, 2)`` matrices in closed form: eigenvalues ``(B, 2)``
    ascending and unit eigenvectors as columns ``(B, 2, 2)`` (each up to its sign)."""
    h = np.asarray(hess, dtype=np.float64).reshape(-1, 2, 2)
    lo, hi, x, y = _eigen_2x2(h)
    v = np.stack([np.stack([-y, x], axis=-1), np.stack([x, y], axis=-1)], axis=-1)
    return np.stack([lo, hi], axis=-1), v


def _implicit_direction_2x2(grad: FloatArray, hess: FloatArray, dt: float) -> FloatArray:
    """:func:`_implicit_direction` for planar states with the closed-form eigen-solve of :func:`eigh_2x2`
    (a few array operations instead of one LAPACK call per matrix; the same direction to rounding)."""
    lo, hi, x, y = _eigen_2x2(hess)
    g0, g1 = grad[:, 0], grad[:, 1]
    c_hi = (x * g0 + y * g1) / (1.0 + dt * np.maximum(hi, 0.0))
    c_lo = (x * g1 - y * g0) / (1.0 + dt * np.maximum(lo, 0.0))
    return -np.stack([c_hi * x - c_lo * y, c_hi * y + c_lo * x], axis=1)


def flow_step(
    q: FloatArray,
    grad: FloatArray,
    hess: FloatArray | None,
    *,
    dt: float,
    max_speed: float,
    free_fn: MaskFn | None = None,
    closed_form: bool = False,
    project_fn: StateFn | None = None,
) -> tuple[FloatArray, FloatArray]:
    """One step of :func:`integrate_flow` for ``B`` states (inputs are not modified).

    The step is ``dq = -(I + dt H_+)^{-1} grad dt`` (``dq = -grad dt`` without a Hessian), its length capped
    at ``max_speed * dt``, projected (``project_fn``), and halved (up to 30 times, then zero) while ``q + dq``
    is not free.

    Parameters
    ----------
    q : array, shape (B, *S)
        States.
    grad : array, shape (B, *S) or (B, n)
        ``grad phi(q)``.
    hess : array, shape (B, n, n), or None
        ``Hess phi(q)`` (``n = prod(S)``): linearly implicit step; None: explicit step.
    dt, max_speed : float
        Step length in time and the speed cap.
    free_fn : callable, optional
        ``(B, *S) -> (B,)`` True in free space.
    closed_form : bool
        With ``n = 2``, solve with the closed-form :func:`eigh_2x2` instead of :func:`numpy.linalg.eigh`
        (cheaper from a few dozen states on, dearer for one; the same step to rounding).
    project_fn : callable, optional
        ``(B, *S) -> (B, *S)`` the projection onto a convex set that holds ``q`` (e.g. a box: componentwise
        clipping): ``q + dq`` is replaced by its projection before the free-space test, so that the halved
        steps stay in the set too.

    Returns
    -------
    new, delta : ndarray, shape (B, *S)
        ``q + dq`` and ``dq``.
    """
    g = np.asarray(grad, dtype=np.float64).reshape(q.shape[0], -1)
    if hess is None:
        direction = -g
    elif closed_form and g.shape[1] == 2:
        direction = _implicit_direction_2x2(g, np.asarray(hess, dtype=np.float64), dt)
    else:
        direction = _implicit_direction(g, hess, dt)
    cap = max_speed * dt
    speed = _row_norms(direction)
    scale = np.where(speed * dt > cap, cap / np.maximum(speed * dt, 1e-300), 1.0)
    delta = (direction * (dt * scale)[:, None]).reshape(q.shape)
    new = q + delta
    if project_fn is not None:
        new = project_fn(new)
        delta = new - q
    if free_fn is not None:
        for _halving in range(30):
            bad = ~free_fn(new)
            if not bad.any():
                break
            delta[bad] *= 0.5
            new[bad] = q[bad] + delta[bad]
        else:
            stuck = ~free_fn(new)
            new[stuck] = q[stuck]
            delta[stuck] = 0.0
    return new, delta


def integrate_flow(
    grad_fn: StateFn,
    q0: ArrayLike,
    *,
    converged_fn: MaskFn,
    dt: float,
    max_speed: float,
    max_steps: int,
    stall_speed: float,
    patience: int = 20,
    hess_fn: StateFn | None = None,
    free_fn: MaskFn | None = None,
    record_every: int = 0,
    absorb_fn: AbsorbFn | None = None,
) -> FlowResult:
    """Integrate ``q' = -grad phi(q)`` from ``B`` starts.

    Parameters
    ----------
    grad_fn : callable
        ``(B, *S) -> (B, *S)`` gradient of ``phi``.
    q0 : array, shape (B, *S)
        Initial states.
    converged_fn : callable
        ``(B, *S) -> (B,)`` True where a state is in the goal set.
    dt, max_speed : float
        Time step and speed cap; a step moves at most ``max_speed * dt``.
    max_steps : int
        Steps before a start is declared :attr:`FlowOutcome.UNFINISHED`.
    stall_speed : float
        A start whose speed stays below this for ``patience`` consecutive steps away from the goal
        set is :attr:`FlowOutcome.STALLED` (a trap, or a saddle it could not leave).
    hess_fn : callable, optional
        ``(B, *S) -> (B, n, n)`` Hessian (``n = prod(S)``); enables linearly implicit steps (planar states
        solved in closed form, :func:`eigh_2x2`).
    free_fn : callable, optional
        ``(B, *S) -> (B,)`` True in free space; steps leaving it are halved (up to 30 times).
    record_every : int
        When > 0, record all states every that many steps (and the initial and final states).
    absorb_fn : callable, optional
        ``(rows, old, new, hess) -> (len(rows),)``, called after each step with the start indices still moving,
        their states before and after it and the Hessians before it (None without ``hess_fn``): True stops a
        start as :attr:`FlowOutcome.MERGED` (it joined the track of another start; the flow is autonomous, so
        from there on it shares that start's fate).
    """
    for name, value in (("dt", dt), ("max_speed", max_speed)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name}={value!r}: must be a finite number > 0")
    if not np.isfinite(stall_speed) or stall_speed < 0:
        raise ValueError(f"stall_speed={stall_speed!r}: must be a finite number >= 0")
    if max_steps < 0:
        raise ValueError(f"max_steps={max_steps!r}: must be >= 0")
    if patience < 1:
        raise ValueError(f"patience={patience!r}: must be >= 1")
    q = np.array(q0, dtype=np.float64, copy=True)
    if q.ndim < 1:
        raise ValueError(f"q0 has shape {q.shape}: must be (B, *S) with a leading batch axis")
    batch = q.shape[0]
    shape = q.shape[1:]
    outcome = np.full(batch, FlowOutcome.UNFINISHED, dtype=np.int64)
    steps = np.zeros(batch, dtype=np.int64)
    path = np.zeros(batch)
    slow = np.zeros(batch, dtype=np.int64)
    active = np.ones(batch, dtype=bool)
    done = converged_fn(q)
    outcome[done] = FlowOutcome.CONVERGED
    active &= ~done
    frames: list[FloatArray] = [q.copy()] if record_every > 0 else []
    for step in range(max_steps):
        if record_every > 0 and step > 0 and step % record_every == 0:
            frames.append(q.copy())
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        qa = q[idx]
        ga = grad_fn(qa)
        ha = None if hess_fn is None else hess_fn(qa)
        new, delta = flow_step(
            qa,
            ga,
            ha,
            dt=dt,
            max_speed=max_speed,
            free_fn=free_fn,
            closed_form=True,
        )
        moved = _row_norms(delta.reshape(idx.size, -1))
        q[idx] = new
        path[idx] += moved
        steps[idx] += 1
        slow[idx] = np.where(moved < stall_speed * dt, slow[idx] + 1, 0)
        reached = converged_fn(new)
        outcome[idx[reached]] = FlowOutcome.CONVERGED
        stalled = ~reached & (slow[idx] >= patience)
        outcome[idx[stalled]] = FlowOutcome.STALLED
        stop = reached | stalled
        if absorb_fn is not None:
            going = np.flatnonzero(~stop)
            if going.size:
                joined = going[absorb_fn(idx[going], qa[going], new[going], None if ha is None else ha[going])]
                outcome[idx[joined]] = FlowOutcome.MERGED
                stop[joined] = True
        active[idx[stop]] = False
    trajectory = np.stack([*frames, q.copy()]) if record_every > 0 else None
    return FlowResult(
        final=q.reshape((batch, *shape)), outcome=outcome, steps=steps, path_length=path, trajectory=trajectory
    )


def _segment_clear(s: FloatArray, p: FloatArray, r: FloatArray, mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Rows whose straight segment ``0 -> s`` ``(B, 2)`` stays outside every valid disc ``(p (B, K, 2), r)``."""
    ss = np.einsum("bi,bi->b", s, s)
    t = np.clip(np.einsum("bki,bi->bk", p, s) / np.maximum(ss, 1e-300)[:, None], 0.0, 1.0)
    gap = local_betas(p - t[..., None] * s[:, None, :], r)
    return np.all((gap > 0) | ~mask, axis=-1)


def _box_projection(box: tuple[ArrayLike, ArrayLike], margin: float, shape: tuple[int, ...]) -> StateFn:
    """The projection ``s -> clip(s, min(lo + m, 0), max(hi - m, 0))`` onto the box of
    :func:`sampled_flow_displacement` (``lo, hi`` of ``shape``; the box always holds ``s = 0``)."""
    if not (np.isfinite(margin) and margin >= 0):
        raise ValueError(f"box_margin={margin!r}: must be a finite number >= 0")
    lo = np.asarray(box[0], dtype=np.float64)
    hi = np.asarray(box[1], dtype=np.float64)
    for name, value in (("lo", lo), ("hi", hi)):
        if value.shape != shape or np.isnan(value).any():
            raise ValueError(f"box {name} has shape {value.shape}: must be {shape} = goal_offset's, without nan")
    low = np.minimum(lo + margin, 0.0)
    high = np.maximum(hi - margin, 0.0)

    def project(s: FloatArray) -> FloatArray:
        return np.asarray(np.clip(s, low, high), dtype=np.float64)

    return project


def speed_rescaling(goal_offset: ArrayLike, grad: ArrayLike, *, speed: float, slow_radius: float) -> FloatArray:
    """The positive scalar ``s(q)`` of the rescaled flow ``q' = -s(q) grad phi``, per row ``(B,)``.

    ``s(q) = v min(1, |q* - q| / r_slow) / |grad phi(q)|``, so that the rescaled flow moves at speed ``v``
    (``speed``) farther than ``slow_radius`` from the goal and at ``v |q* - q| / slow_radius`` nearer,
    whatever the gain. A positive rescaling of a field keeps its
    integral curves (see docs/theory.md, "What is true"). ``s = 0`` where ``grad phi = 0`` (the goal and the
    critical points: the flow rests there, as the unscaled one does).

    Parameters
    ----------
    goal_offset : array, shape (B, 2)
        ``q* - q``.
    grad : array, shape (B, 2)
        ``grad phi(q)``.
    speed, slow_radius : float
        ``v`` and ``r_slow``, both ``> 0``.
    """
    g = np.asarray(goal_offset, dtype=np.float64)
    norm = np.linalg.norm(np.asarray(grad, dtype=np.float64), axis=-1)
    ramp = np.minimum(1.0, np.linalg.norm(g, axis=-1) / slow_radius)
    return np.where(norm > 0.0, speed * ramp / np.where(norm > 0.0, norm, 1.0), 0.0)


def sampled_flow_displacement(
    goal_offset: ArrayLike,
    obstacle_offsets: ArrayLike,
    radii: ArrayLike,
    valid: ArrayLike | None,
    k_a: ArrayLike,
    profile: RepulsiveProfile,
    *,
    dt: float,
    max_speed: float,
    substeps: int,
    slow_radius: float | None = None,
    box: tuple[ArrayLike, ArrayLike] | None = None,
    box_margin: float = 0.0,
) -> FloatArray:
    """Displacement over ``dt`` of the saturated navigation flow ``q' = sat(-grad phi)``, per robot (row).

    Integrated in the robot-centred frame from sensed data alone (arguments of
    :func:`rantzer_envs.core.navigation.local_grad_phi`): obstacles are static, so after a displacement
    ``s`` the goal offset is ``g - s`` and the obstacle offsets ``p_o - s`` exactly. ``substeps`` steps of
    :func:`flow_step` of length ``h = dt / substeps``, linearly implicit ``(I + h H_+) ds = -h grad phi``,
    each capped at ``max_speed * h`` and halved while it would end inside an obstacle; hence
    ``|s| <= max_speed * dt``. A zero-order hold of ``s / dt`` travels the straight segment ``0 -> s``; where
    that chord would cut an obstacle (the flow sliding along a surface), ``s`` is the furthest substep
    point whose chord is clear (else the first substep, halved up to 30 times, else zero).

    With ``slow_radius`` the flow is the rescaled one, ``q' = -s(q) grad phi`` (:func:`speed_rescaling` with
    ``speed = max_speed``): each substep scales the gradient and the Hessian by ``s`` at its start, i.e. it
    is the linearly implicit step of the flow of ``-s grad phi`` with ``s`` frozen over the substep, whose
    integral curves are those of ``-grad phi``. Near a minimum ``s H`` is large and the step tends to the
    Newton step, so the rescaled flow settles at a spurious minimum as the unscaled one does.

    With ``box`` the flow is confined to a box (the arena walls, which ``phi`` does not contain: its flow
    can leave the arena where an obstacle near a wall deflects it outwards): every substep is projected
    onto the box ``lo + m <= s <= hi - m`` (``m = box_margin``; componentwise clipping, the projected flow,
    which slides along a wall), so the robot never reaches a wall. A robot already nearer than ``m`` to a
    wall does not move towards it. The box is convex and holds ``0``, so the chord ``0 -> s`` stays in it.

    Parameters
    ----------
    goal_offset : array, shape (B, 2)
    obstacle_offsets : array, shape (B, K, 2)
    radii : array, shape (B, K)
    valid : array of bool, shape (B, K), or None
    k_a : float or array, shape (B,)
    profile : RepulsiveProfile
    dt, max_speed : float
        Horizon (the env's control period) and speed limit, both ``> 0``.
    substeps : int
        Flow steps per ``dt``, ``>= 1``.
    slow_radius : float or None
        None: the saturated flow; a number ``> 0``: the rescaled flow slowing down within it of the goal.
    box : (lo, hi) of arrays of shape (B, 2), optional
        The allowed displacements of the robot centre: its offsets to the walls ``x = x_min, y = y_min``
        (``lo``) and ``x = x_max, y = y_max`` (``hi``), already moved inwards by the robot radius;
        ``-inf`` / ``inf`` where no wall is known.
    box_margin : float
        ``m >= 0``: the distance kept from the box.

    Returns
    -------
    ndarray, shape (B, 2)
        ``s``; ``nan`` for a robot that starts inside a valid obstacle.
    """
    for name, value in (("dt", dt), ("max_speed", max_speed)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name}={value!r}: must be a finite number > 0")
    if not is_int(substeps) or substeps < 1:
        raise ValueError(f"substeps={substeps!r}: must be an integer >= 1")
    if slow_radius is not None and not (np.isfinite(slow_radius) and slow_radius > 0):
        raise ValueError(f"slow_radius={slow_radius!r}: must be None or a finite number > 0")
    g = np.asarray(goal_offset, dtype=np.float64)
    if g.ndim != 2:
        raise ValueError(f"goal_offset has shape {g.shape}: must be (B, 2)")
    p = np.asarray(obstacle_offsets, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    mask = np.ones(r.shape, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    local_grad_phi(g, p, r, mask, k_a, profile)  # validates every shape once

    def free(s: FloatArray) -> NDArray[np.bool_]:
        return np.all((local_betas(p - s[:, None, :], r) > 0) | ~mask, axis=-1)

    project = None if box is None else _box_projection(box, box_margin, g.shape)

    h = dt / int(substeps)
    s = np.zeros_like(g)
    start_free = free(s)
    path = []
    for _ in range(int(substeps)):
        grad, hess = local_grad_hess_phi(g - s, p - s[:, None, :], r, mask, k_a, profile)
        if slow_radius is not None:
            scale = speed_rescaling(g - s, grad, speed=max_speed, slow_radius=slow_radius)
            grad = grad * scale[:, None]
            hess = hess * scale[:, None, None]
        s, _ = flow_step(s, grad, hess, dt=h, max_speed=max_speed, free_fn=free, project_fn=project)
        path.append(s)
    # The held action travels the chord 0 -> s. Where the flow hugs a surface the chord of its whole path
    # can cut the obstacle: take the furthest point of the path whose chord is clear, else halve the first.
    out = s.copy()
    pending = ~_segment_clear(out, p, r, mask)
    for point in path[-2::-1]:
        if not pending.any():
            break
        rows = np.flatnonzero(pending)
        clear = _segment_clear(point[rows], p[rows], r[rows], mask[rows])
        out[rows[clear]] = point[rows[clear]]
        pending[rows[clear]] = False
    for halving in range(30):
        if not pending.any():
            break
        rows = np.flatnonzero(pending)
        out[rows] = 0.5 * (path[0][rows] if halving == 0 else out[rows])
        pending[rows] = ~_segment_clear(out[rows], p[rows], r[rows], mask[rows])
    out[pending] = 0.0
    out[~start_free] = np.nan
    return out
