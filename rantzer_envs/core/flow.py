"""Batched gradient flow ``q' = -grad phi`` for many initial conditions at once.

Each step is *linearly implicit* when a Hessian is given (``(I + h H_+) dq = -h grad phi`` with the
negative eigenvalues of ``H`` clipped to zero, so minima are approached like Newton's method and stiff
obstacle boundaries do not make the step chatter) and explicit otherwise; either way the step length
is capped at ``max_speed * dt`` (norm saturation keeps the direction). A step that would leave free
space is halved until it does not. Starts stop independently on convergence or stall.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.core.profile import FloatArray

StateFn = Callable[[FloatArray], FloatArray]
MaskFn = Callable[[FloatArray], NDArray[np.bool_]]


class FlowOutcome(IntEnum):
    """How one start of :func:`integrate_flow` ended."""

    CONVERGED = 0
    STALLED = 1
    UNFINISHED = 2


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


def _implicit_direction(grad: FloatArray, hess: FloatArray, dt: float) -> FloatArray:
    """``-(I + dt H_+)^{-1} grad`` for ``grad (B, n)``, ``hess (B, n, n)``."""
    w, v = np.linalg.eigh(hess)
    w = np.maximum(w, 0.0)
    coords = np.einsum("bji,bj->bi", v, grad) / (1.0 + dt * w)
    return -np.einsum("bij,bj->bi", v, coords)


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
        ``(B, *S) -> (B, n, n)`` Hessian (``n = prod(S)``); enables linearly implicit steps.
    free_fn : callable, optional
        ``(B, *S) -> (B,)`` True in free space; steps leaving it are halved (up to 30 times).
    record_every : int
        When > 0, record all states every that many steps (and the initial and final states).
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
    cap = max_speed * dt
    frames: list[FloatArray] = [q.copy()] if record_every > 0 else []
    for step in range(max_steps):
        if record_every > 0 and step > 0 and step % record_every == 0:
            frames.append(q.copy())
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        qa = q[idx]
        g = grad_fn(qa).reshape(idx.size, -1)
        if hess_fn is not None:
            direction = _implicit_direction(g, hess_fn(qa), dt)
        else:
            direction = -g
        speed = np.linalg.norm(direction, axis=1)
        scale = np.where(speed * dt > cap, cap / np.maximum(speed * dt, 1e-300), 1.0)
        delta = (direction * (dt * scale)[:, None]).reshape(qa.shape)
        new = qa + delta
        if free_fn is not None:
            for _halving in range(30):
                bad = ~free_fn(new)
                if not bad.any():
                    break
                delta[bad] *= 0.5
                new[bad] = qa[bad] + delta[bad]
            else:
                stuck = ~free_fn(new)
                new[stuck] = qa[stuck]
                delta[stuck] = 0.0
        moved = np.linalg.norm(delta.reshape(idx.size, -1), axis=1)
        q[idx] = new
        path[idx] += moved
        steps[idx] += 1
        slow[idx] = np.where(moved < stall_speed * dt, slow[idx] + 1, 0)
        reached = converged_fn(new)
        outcome[idx[reached]] = FlowOutcome.CONVERGED
        stalled = ~reached & (slow[idx] >= patience)
        outcome[idx[stalled]] = FlowOutcome.STALLED
        active[idx[reached | stalled]] = False
    trajectory = np.stack([*frames, q.copy()]) if record_every > 0 else None
    return FlowResult(
        final=q.reshape((batch, *shape)), outcome=outcome, steps=steps, path_length=path, trajectory=trajectory
    )
