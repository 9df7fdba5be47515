"""Critical points of a formation in a world of obstacles, with or without a goal, in the full ``R^{2N}``
(docs/theory.md, "A formation sent to a goal" and "Formations").

A :class:`FormationWorld` is a formation spec with circular obstacles, optional arena walls and an optional goal
``q*`` (``task="goal"`` of ``formation_v1``). Its potential is ``phi_G`` of
:mod:`rantzer_envs.core.formation` (``a + r_F + r_O + g``; without a goal ``g = 0``). The obstacles (and the goal)
break the translation invariance of ``phi``, so the search and the classification work in all ``2N``
dimensions: Newton solves ``H s = -grad phi_G`` on the whole Hessian, and a critical point is classified by the
eigenvalues of ``Hess phi_G``. Without a goal, a critical point where no robot is in an obstacle's zone is a
critical point of the shape task's ``phi`` and is classified modulo translation as there
(:mod:`rantzer_envs.audit.formation_critical`).

A **certified spurious minimum** is Newton-converged, has every eigenvalue positive (above
:data:`~rantzer_envs.audit.formation_critical.EIG_TOL` of the largest in modulus) and is not the task's target:
the goal configuration ``q* + c`` (goal task) or a point of ``Phi`` (shape task).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.audit.formation_critical import (
    FORMATION_TOL,
    MERGE_TOL,
    FormationNewton,
    block_newton_solve,
    damped_newton,
    eigen_kind,
    translation_complement,
)
from rantzer_envs.audit.newton import GRAD_TOL
from rantzer_envs.core import formation as fcore
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import FormationSpec, NavScene, Point, as_arena, as_point


@dataclass(frozen=True)
class FormationWorld:
    """A formation among obstacles and walls, with an optional goal.

    Parameters
    ----------
    spec : FormationSpec
        Robots, graph, offsets, repulsion (shared by robot-robot and robot-obstacle terms).
    centers : array, shape (M, 2)
        Obstacle centres.
    radii : array, shape (M,)
        Obstacle radii ``r_o > 0`` (inflated by ``r_a`` in ``beta_io``).
    arena : ((xmin, ymin), (xmax, ymax)), optional
        The walls: not in the potential (as in navigation), they hold the flows and bound the starts; critical
        points outside it are reported as such.
    goal : (x, y), optional
        ``q*`` of the goal task; None: the shape task with obstacles.
    goal_ratio : float
        ``k_g / k_f`` (``formation_v1``'s default goal gain equals the paper ``k_f``: ratio 1). The audited gain
        scales both.
    name : str
    """

    spec: FormationSpec
    centers: FloatArray
    radii: FloatArray
    arena: tuple[Point, Point] | None = None
    goal: Point | None = None
    goal_ratio: float = 1.0
    name: str = "custom"
    inflated: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        c = np.array(self.centers, dtype=np.float64).reshape(-1, 2)
        r = np.array(self.radii, dtype=np.float64).reshape(-1)
        if c.shape[0] != r.shape[0]:
            raise ValueError(f"radii: {r.shape[0]} radii for {c.shape[0]} obstacle centers")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r))):
            raise ValueError("centers, radii: obstacle centers and radii must be finite")
        if np.any(r <= 0):
            raise ValueError(f"radii[{int(np.argmin(r))}]={float(np.min(r))!r}: obstacle radii must be > 0")
        c.setflags(write=False)
        r.setflags(write=False)
        set_(self, "centers", c)
        set_(self, "radii", r)
        inflated = r + self.spec.robot_radius
        inflated.setflags(write=False)
        set_(self, "inflated", inflated)
        set_(self, "arena", as_arena(self.arena))
        ratio = float(self.goal_ratio)
        if not (np.isfinite(ratio) and ratio > 0):
            raise ValueError(f"goal_ratio={self.goal_ratio!r}: k_g / k_f must be a finite number > 0")
        set_(self, "goal_ratio", ratio)
        if self.goal is not None:
            set_(self, "goal", as_point(self.goal, "goal"))
            self._check_goal()
        if self.goal is None and c.shape[0] == 0:
            raise ValueError(
                "obstacles, goal: a world without obstacles and without a goal is the shape task; audit the "
                "formation spec itself"
            )

    def _check_goal(self) -> None:
        slots = self.slots
        r_a = self.spec.robot_radius
        if self.arena is not None:
            (x0, y0), (x1, y1) = self.arena
            out = (slots[:, 0] - r_a < x0) | (slots[:, 0] + r_a > x1) | (slots[:, 1] - r_a < y0)
            out |= slots[:, 1] + r_a > y1
            if out.any():
                i = int(np.argmax(out))
                raise ValueError(
                    f"goal={list(self.goal or ())}: the goal slot q* + c_{i} = {slots[i].round(6).tolist()} of robot "
                    f"{i} lies outside arena={self.arena} (shrunk by the robot radius); every goal slot must be inside"
                )
        if self.centers.shape[0]:
            beta = fcore.obstacle_betas(slots, self.centers, self.inflated)
            d = self.spec.repulsion.d
            bad = np.argwhere(beta < d)
            if bad.size:
                i, o = (int(v) for v in bad[0])
                where = "inside" if beta[i, o] <= 0 else "inside the repulsion zone of"
                raise ValueError(
                    f"goal={list(self.goal or ())}: the goal slot q* + c_{i} = {slots[i].round(6).tolist()} of robot "
                    f"{i} lies {where} obstacle {o} (beta={beta[i, o]:.6g}); every goal slot must be clear of every "
                    "obstacle's repulsion zone"
                )

    @classmethod
    def from_scene(
        cls,
        spec: FormationSpec,
        scene: NavScene,
        *,
        goal: Point | None = None,
        task: str = "goal",
        goal_ratio: float = 1.0,
        name: str | None = None,
    ) -> FormationWorld:
        """The obstacles and arena of a navigation scene; ``task="goal"`` takes ``goal`` (default the scene's)."""
        if task not in ("shape", "goal"):
            raise ValueError(f"task={task!r}: must be 'shape' or 'goal'")
        if task == "shape" and goal is not None:
            raise ValueError(f"goal={goal!r}: only task='goal' has a goal")
        where = scene.goal if goal is None else goal
        return cls(
            spec=spec,
            centers=np.asarray(scene.centers, dtype=np.float64).reshape(-1, 2),
            radii=np.asarray(scene.radii, dtype=np.float64),
            arena=scene.arena,
            goal=where if task == "goal" else None,
            goal_ratio=goal_ratio,
            name=name or f"{spec.name}@{scene.name}",
        )

    # -- geometry ------------------------------------------------------------------------------------------------
    @property
    def num_robots(self) -> int:
        return self.spec.num_robots

    @property
    def task(self) -> str:
        """``goal`` or ``shape``."""
        return "shape" if self.goal is None else "goal"

    @property
    def slots(self) -> FloatArray:
        """Goal slots ``q* + c_i`` ``(N, 2)`` (the centred shape when there is no goal)."""
        g = np.zeros(2) if self.goal is None else np.asarray(self.goal, dtype=np.float64)
        return np.asarray(self.spec.desired, dtype=np.float64) + g

    @property
    def shortest_edge(self) -> float:
        return float(np.min(np.linalg.norm(self.spec.offset_array, axis=1)))

    def goal_gain(self, k_f: float) -> float:
        """``k_g`` at formation gain ``k_f`` (0 without a goal)."""
        return 0.0 if self.goal is None else self.goal_ratio * k_f

    def _goal_point(self) -> FloatArray:
        return np.zeros(2) if self.goal is None else np.asarray(self.goal, dtype=np.float64)

    def potential(self, k_f: float, q: FloatArray) -> FloatArray:
        """``phi_G`` at ``q`` ``(..., N, 2)``, shape ``(...)``."""
        s = self.spec
        return fcore.phi_goal(
            q, s.edge_array, s.offset_array, k_f, s.repulsion, s.robot_radius, s.sensing_range,
            s.desired, self._goal_point(), self.goal_gain(k_f), self.centers, self.inflated,
        )  # fmt: skip

    def gradient(self, k_f: float, q: FloatArray) -> FloatArray:
        """``grad phi_G`` at ``q`` ``(..., N, 2)``, same shape."""
        s = self.spec
        return fcore.grad_phi_goal(
            q, s.edge_array, s.offset_array, k_f, s.repulsion, s.robot_radius, s.sensing_range,
            s.desired, self._goal_point(), self.goal_gain(k_f), self.centers, self.inflated,
        )  # fmt: skip

    def hessian(self, k_f: float, q: FloatArray) -> FloatArray:
        """``Hess phi_G`` at ``q`` ``(..., N, 2)``, shape ``(..., 2N, 2N)``."""
        s = self.spec
        return fcore.hess_phi_goal(
            q, s.edge_array, s.offset_array, k_f, s.repulsion, s.robot_radius, s.sensing_range,
            self.goal_gain(k_f), self.centers, self.inflated,
        )  # fmt: skip

    def free_gap(self, q: FloatArray) -> FloatArray:
        """Smallest surface gap per configuration ``(B,)`` over robot pairs (``|q_i - q_j| - 2 r_a``) and
        robot-obstacle pairs (``|q_i - q_o| - R_o``); negative on contact or overlap."""
        diff = fcore.pair_offsets(q)
        n = q.shape[-2]
        dist = np.sqrt(np.einsum("...i,...i->...", diff, diff)) + np.where(np.eye(n, dtype=bool), np.inf, 0.0)
        gap = np.min(dist, axis=(-2, -1)) - 2.0 * self.spec.robot_radius
        if self.centers.shape[0]:
            od = q[..., :, None, :] - self.centers
            odist = np.sqrt(np.einsum("...i,...i->...", od, od)) - self.inflated
            gap = np.minimum(gap, np.min(odist, axis=(-2, -1)))
        return gap

    def in_arena(self, q: FloatArray) -> NDArray[np.bool_]:
        """Every robot inside the arena shrunk by its radius, ``(B,)`` (True without an arena)."""
        if self.arena is None:
            return np.ones(q.shape[:-2], dtype=bool)
        (x0, y0), (x1, y1) = self.arena
        r = self.spec.robot_radius
        x, y = q[..., 0], q[..., 1]
        return np.all((x - r > x0) & (x + r < x1) & (y - r > y0) & (y + r < y1), axis=-1)

    def target_error(self, q: FloatArray) -> FloatArray:
        """Distance to the task's target ``(...)``: largest ``|q_i - q* - c_i|`` (goal) or edge error (shape)."""
        if self.goal is not None:
            err = fcore.goal_errors(q, self.spec.desired, self._goal_point())
        else:
            err = fcore.edge_errors(q, self.spec.edge_array, self.spec.offset_array)
        return np.max(np.linalg.norm(err, axis=-1), axis=-1)

    def active_obstacles(self, q: FloatArray) -> list[int]:
        """Obstacles whose repulsion zone holds some robot of ``q`` ``(N, 2)``."""
        if not self.centers.shape[0]:
            return []
        beta = fcore.obstacle_betas(q, self.centers, self.inflated)
        return [int(o) for o in np.flatnonzero(np.any(beta < self.spec.repulsion.d, axis=0))]

    def to_dict(self) -> dict[str, Any]:
        """Plain data: the spec's name, edges and offsets, the obstacles, the arena, the goal and ``k_g / k_f``."""
        return {
            "name": self.name,
            "formation": self.spec.name,
            "num_robots": self.num_robots,
            "edges": [list(e) for e in self.spec.edges],
            "offsets": [list(c) for c in self.spec.offsets],
            "obstacles": [{"center": c.tolist(), "radius": float(r)} for c, r in zip(self.centers, self.radii)],
            "arena": None if self.arena is None else [list(self.arena[0]), list(self.arena[1])],
            "goal": None if self.goal is None else list(self.goal),
            "goal_ratio": self.goal_ratio,
        }


@dataclass(frozen=True)
class WorldCriticalPoint:
    """One critical point of ``phi_G``.

    Attributes
    ----------
    q : ndarray, shape (N, 2)
    kind : str
        ``minimum``, ``saddle``, ``maximum`` or ``degenerate``.
    eigenvalues : ndarray
        Of ``Hess phi_G`` (``2N``), or modulo translation (``2N - 2``) at a shape-task point clear of every zone.
    phi, grad_norm : float
    target_error : float
        Largest ``|q_i - q* - c_i|`` (goal task) or edge error (shape task).
    at_target : bool
        At the goal configuration (goal task) or in ``Phi`` (shape task), to :data:`FORMATION_TOL` of the
        shortest edge.
    in_arena : bool
    obstacles : tuple of int
        The obstacles whose zones hold a robot.
    """

    q: FloatArray
    kind: str
    eigenvalues: FloatArray
    phi: float
    grad_norm: float
    target_error: float
    at_target: bool
    in_arena: bool
    obstacles: tuple[int, ...]

    @property
    def spurious_minimum(self) -> bool:
        """A certified spurious minimum: Newton-converged, positive definite, not the target, in the arena."""
        return self.kind == "minimum" and not self.at_target and self.in_arena

    def to_dict(self) -> dict[str, Any]:
        """The JSON mapping."""
        return {
            "kind": self.kind,
            "spurious_minimum": self.spurious_minimum,
            "at_target": self.at_target,
            "in_arena": self.in_arena,
            "q": self.q.tolist(),
            "eigenvalues": self.eigenvalues.tolist(),
            "phi": self.phi,
            "grad_norm": self.grad_norm,
            "target_error": self.target_error,
            "obstacles": list(self.obstacles),
        }


def _tolerance(world: FormationWorld, k_f: float, q: FloatArray, grad: FloatArray) -> FloatArray:
    """``max(GRAD_TOL, 1e-13 x scale)`` per configuration, scale the sizes of the attractive and repulsive parts."""
    s = world.spec
    attract = fcore.grad_phi(q, s.edge_array, s.offset_array, k_f, s.repulsion, s.robot_radius, 0.0)
    attract = attract + 2.0 * world.goal_gain(k_f) * fcore.goal_errors(q, s.desired, world._goal_point())
    b = len(q)
    rep = grad - attract
    scale = np.linalg.norm(attract.reshape(b, -1), axis=1) + np.linalg.norm(rep.reshape(b, -1), axis=1)
    return np.maximum(GRAD_TOL, 1e-13 * scale)


def _newton_steps(hess: FloatArray, grad: FloatArray) -> FloatArray:
    """``s`` ``(B, 2N)`` with ``H s = -g`` (:func:`~rantzer_envs.audit.formation_critical.block_newton_solve`)."""
    return block_newton_solve(hess, -grad, max_norm=1e12)


@dataclass(frozen=True)
class WorldNewton(FormationNewton):
    """Final configurations ``q`` ``(B, N, 2)``, ``converged`` ``(B,)``, final ``|grad phi_G|`` ``(B,)``."""


def newton_world(
    world: FormationWorld, k_f: float, starts: FloatArray, *, max_iter: int = 80, polish: int = 3
) -> WorldNewton:
    """Batched damped Newton on ``grad phi_G = 0`` in ``R^{2N}`` from ``starts`` ``(B, N, 2)``: each robot's move
    capped at half the smallest free gap (robots and obstacles), Armijo backtracking on ``|g|^2``, ``polish``
    full steps after convergence (kept only if ``|g|`` does not grow)."""
    q0 = np.asarray(starts, dtype=np.float64)
    n = world.num_robots

    def step(qa: FloatArray, ga: FloatArray) -> FloatArray:
        return _newton_steps(world.hessian(k_f, qa), ga.reshape(len(qa), -1)).reshape(len(qa), n, 2)

    q, converged, gnorm = damped_newton(
        q0,
        world.free_gap(q0) > 0,
        lambda x: world.gradient(k_f, x),
        step,
        world.free_gap,
        lambda x, g: _tolerance(world, k_f, x, g),
        max_iter=max_iter,
        polish=polish,
    )
    return WorldNewton(q=q, converged=converged, grad_norm=gnorm)


def classify_world(world: FormationWorld, k_f: float, q: FloatArray, grad_norm: float) -> WorldCriticalPoint:
    """Classify the converged critical point ``q`` ``(N, 2)`` by the eigenvalues of ``Hess phi_G`` (modulo
    translation for a shape-task point clear of every obstacle zone)."""
    hess = world.hessian(k_f, q)
    touched = tuple(world.active_obstacles(q))
    if world.goal is None and not touched:
        basis = translation_complement(world.num_robots)
        hess = basis.T @ hess @ basis
    eig = np.asarray(np.linalg.eigvalsh(hess), dtype=np.float64)
    kind = eigen_kind(eig)
    err = float(world.target_error(q))
    return WorldCriticalPoint(
        q=np.array(q, dtype=np.float64),
        kind=kind,
        eigenvalues=eig,
        phi=float(world.potential(k_f, q)),
        grad_norm=float(grad_norm),
        target_error=err,
        at_target=bool(err <= FORMATION_TOL * world.shortest_edge),
        in_arena=bool(world.in_arena(q[None])[0]),
        obstacles=touched,
    )


def merge_world_points(world: FormationWorld, points: list[WorldCriticalPoint]) -> list[WorldCriticalPoint]:
    """Distinct points (the first of each group; shape-task points clear of every zone compared after centring),
    spurious minima first, then by ``phi``."""
    scale = MERGE_TOL * world.shortest_edge

    def key(p: WorldCriticalPoint) -> FloatArray:
        return p.q - p.q.mean(axis=0) if world.goal is None and not p.obstacles else p.q

    kept: list[WorldCriticalPoint] = []
    for p in points:
        if all(
            bool(p.obstacles) != bool(k.obstacles) or np.max(np.linalg.norm(key(p) - key(k), axis=1)) > scale
            for k in kept
        ):
            kept.append(p)
    return sorted(kept, key=lambda p: (not p.spurious_minimum, p.at_target, p.phi))


def solve_world_points(world: FormationWorld, k_f: float, seeds: FloatArray) -> list[WorldCriticalPoint]:
    """Newton from every seed ``(B, N, 2)``; the converged ends, classified and merged."""
    if len(seeds) == 0:
        return []
    result = newton_world(world, k_f, np.asarray(seeds, dtype=np.float64))
    pts = [
        classify_world(world, k_f, result.q[i], float(result.grad_norm[i])) for i in np.flatnonzero(result.converged)
    ]
    return merge_world_points(world, pts)
