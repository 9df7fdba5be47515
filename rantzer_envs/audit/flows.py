"""Gradient flows of a scene: the core's batched integrator applied to navigation and formations."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rantzer_envs.audit.field import SceneField
from rantzer_envs.core import formation as fcore
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.flow import AbsorbFn, FlowResult, integrate_flow
from rantzer_envs.scenes.model import FormationSpec, NavScene
from rantzer_envs.scenes.spatial import planar_norm


def navigation_flow(
    scene: NavScene,
    k_a: float,
    starts: ArrayLike,
    *,
    dt: float = 0.05,
    max_speed: float = 1.0,
    max_steps: int = 4000,
    goal_tolerance: float = 0.05,
    stall_speed: float | None = None,
    patience: int = 20,
    record_every: int = 0,
    field: SceneField | None = None,
    absorb_fn: AbsorbFn | None = None,
) -> FlowResult:
    """Integrate ``q' = -grad phi`` of ``scene`` at gain ``k_a`` from ``starts`` ``(B, 2)``.

    ``stall_speed`` defaults to ``0.1 * 2 k_a * goal_tolerance``, well below the attractive speed
    anywhere outside the goal tolerance, so only traps (and saddles it could not leave) stall.
    With ``field`` (a :class:`~rantzer_envs.audit.field.SceneField` of ``scene``, typically indexed) the
    potential is evaluated through it: each point sees only the obstacles whose zones reach it.
    ``absorb_fn`` (e.g. a :class:`~rantzer_envs.audit.merging.TrackCache`) stops starts that join the
    track of another as :attr:`~rantzer_envs.core.flow.FlowOutcome.MERGED`.
    """
    if not np.isfinite(k_a) or k_a <= 0:
        raise ValueError(f"k_a={k_a!r}: must be a finite number > 0")
    goal = np.asarray(scene.goal)
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)

    last: list[np.ndarray] = []  # [q, Hess phi(q)] of the latest gradient call (the flow asks for both at q)

    def grad(q: np.ndarray) -> np.ndarray:
        if field is not None:
            g, h = field.gradient_and_hessian(q, np.full(q.shape[:-1], k_a))
            last[:] = [q, h]
            return g
        return ncore.grad_phi(q, goal, k_a, *args)

    def hess(q: np.ndarray) -> np.ndarray:
        if field is not None:
            if last and last[0] is q:
                return last[1]
            return field.hessian(q, np.full(q.shape[:-1], k_a))
        return ncore.hess_phi(q, goal, k_a, *args)

    def converged(q: np.ndarray) -> np.ndarray:
        return planar_norm(q - goal) < goal_tolerance

    seen: list[np.ndarray] = []  # [q, free(q)] of the latest free-space test

    def free(q: np.ndarray) -> np.ndarray:
        if field is not None:
            # a step that leaves free space is halved and tested again: test only the rows that moved
            if seen and seen[0].shape == q.shape:
                moved = (q[:, 0] != seen[0][:, 0]) | (q[:, 1] != seen[0][:, 1])
                out = seen[1].copy()
                if moved.any():
                    out[moved] = field.free(q[moved])
            else:
                out = field.free(q)
            seen[:] = [q.copy(), out]
            return out
        betas = scene.betas(q)
        return np.all(betas > 0, axis=-1) if betas.shape[-1] else np.ones(q.shape[0], dtype=bool)

    q0 = np.asarray(starts, dtype=np.float64)
    if q0.ndim == 0 or q0.shape[-1] != 2:
        raise ValueError(f"starts has shape {q0.shape}: must be (B, 2) (leading axes are flattened)")
    q0 = q0.reshape(-1, 2)
    if not np.all(np.isfinite(q0)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(q0), axis=1))[0])
        raise ValueError(f"starts[{bad}]={q0[bad].tolist()}: must be finite")
    if len(scene.obstacles):
        blocked = ~free(q0)
        if blocked.any():
            bad = int(np.flatnonzero(blocked)[0])
            raise ValueError(
                f"starts[{bad}]={q0[bad].tolist()}: inside an (inflated) obstacle; "
                f"{int(blocked.sum())} of {len(q0)} starts are not in free space"
            )
    return integrate_flow(
        grad,
        q0,
        converged_fn=converged,
        dt=dt,
        max_speed=max_speed,
        max_steps=max_steps,
        stall_speed=0.1 * 2 * k_a * goal_tolerance if stall_speed is None else stall_speed,
        patience=patience,
        record_every=record_every,
        hess_fn=hess,
        free_fn=free,
        absorb_fn=absorb_fn,
    )


def formation_flow(
    spec: FormationSpec,
    k_f: float,
    starts: ArrayLike,
    *,
    dt: float = 0.05,
    max_speed: float = 1.0,
    max_steps: int = 4000,
    tolerance: float | None = None,
    stall_speed: float | None = None,
    patience: int = 20,
    record_every: int = 0,
) -> FlowResult:
    """Integrate controller (8), ``q' = -(1/2) grad phi``, from ``starts`` ``(B, N, 2)``.

    Converged when every edge error ``|q_i - q_j - c_ij|`` is below ``tolerance`` (default: 5% of
    the shortest desired edge). Explicit, norm-saturated steps.
    """
    if not np.isfinite(k_f) or k_f <= 0:
        raise ValueError(f"k_f={k_f!r}: must be a finite number > 0")
    edges, offsets = spec.edge_array, spec.offset_array
    tol = 0.05 * float(np.min(np.linalg.norm(offsets, axis=1))) if tolerance is None else tolerance

    def grad(q: np.ndarray) -> np.ndarray:
        return -fcore.controller_8(q, spec.table, k_f, spec.repulsion, spec.robot_radius, spec.sensing_range)

    def converged(q: np.ndarray) -> np.ndarray:
        err = fcore.edge_errors(q, edges, offsets)
        return np.all(np.linalg.norm(err, axis=-1) < tol, axis=-1)

    def free(q: np.ndarray) -> np.ndarray:
        beta = fcore.pair_betas(q, spec.robot_radius)
        n = q.shape[-2]
        diagonal = np.eye(n, dtype=bool)  # beta_ii = -4 r_a^2 is no collision
        return np.all((beta > 0) | diagonal, axis=(-2, -1))

    q0 = np.asarray(starts, dtype=np.float64)
    if q0.ndim != 3 or q0.shape[1:] != (spec.num_robots, 2):
        raise ValueError(f"starts has shape {q0.shape}: must be (B, {spec.num_robots}, 2)")
    if not np.all(np.isfinite(q0)):
        raise ValueError("starts: every position must be finite")
    blocked = ~free(q0)
    if blocked.any():
        bad = int(np.flatnonzero(blocked)[0])
        raise ValueError(
            f"starts[{bad}]: robots overlap (|q_i - q_j| <= 2 robot_radius); starts must be collision free"
        )
    return integrate_flow(
        grad,
        q0,
        converged_fn=converged,
        dt=dt,
        max_speed=max_speed,
        max_steps=max_steps,
        stall_speed=0.1 * k_f * tol if stall_speed is None else stall_speed,
        patience=patience,
        record_every=record_every,
        free_fn=free,
    )
