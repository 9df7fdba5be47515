"""The audit of a formation among obstacles (``formation_v1`` worlds, shape or goal task): bound (11) and the goal
bound, the critical points of ``phi_G`` in ``R^{2N}``, the certified spurious minima, the safe gain and the
trapped fraction of controller (8) with the obstacle and goal terms (docs/theory.md, "A formation sent to a goal").

The audited gain ``k`` is ``k_f``; the goal gain follows it, ``k_g = goal_ratio x k`` (``formation_v1``'s
default goal gain is the paper ``k_f``, ratio 1), so the safe gain is the common gain of the attraction above
which no certified spurious minimum is found. Seeds of the Newton search: the formed shape translated to uniform
points of the arena and uniform random configurations (both clear of every obstacle), given starts, and the
stalled ends of the flow from them. The obstacles are clustered as in the navigation auditor
(:func:`rantzer_envs.audit.geometry.cluster_labels`): each certified minimum names the clusters it presses on.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from rantzer_envs.audit.basins import check_seed, clopper_pearson
from rantzer_envs.audit.formation import FormationBasins, with_gains_and_basins
from rantzer_envs.audit.formation_search import SafeGain, safe_formation_gain
from rantzer_envs.audit.formation_world import FormationWorld, WorldCriticalPoint, solve_world_points
from rantzer_envs.audit.geometry import cluster_labels
from rantzer_envs.audit.progress import AuditProgress
from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_formation
from rantzer_envs.core.flow import FlowOutcome, FlowResult, integrate_flow
from rantzer_envs.core.formation import gain_bound_goal
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene, Obstacle
from rantzer_envs.validation import as_int, as_real

#: Formed starts and random configurations seeding the critical-point search.
SEED_COUNTS = (48, 16)
#: Flow steps of the seeding flows and of the basins.
FLOW_STEPS = 6000
#: A flow converged when its target error is below this fraction of the shortest edge.
FLOW_TOL = 0.05


def flow_dt(world: FormationWorld, k_f: float) -> float:
    """``min(0.05, 1 / (2 k_f max |N_i| + k_g))``: an explicit step of the attraction of
    ``q' = -(1/2) grad phi_G`` (rate at most ``2 k_f max |N_i| + k_g``) stays stable."""
    rate = 2.0 * k_f * float(np.max(world.spec.degrees)) + world.goal_gain(k_f)
    return float(min(0.05, 1.0 / rate))


def world_flow(
    world: FormationWorld,
    k_f: float,
    starts: FloatArray,
    *,
    max_steps: int = FLOW_STEPS,
    record_every: int = 0,
) -> FlowResult:
    """Integrate ``q' = -(1/2) grad phi_G`` (controller (8) with the obstacle and goal terms) from ``starts``
    ``(B, N, 2)``: linearly implicit steps (``(I + dt H_+) dq = -dt g``, stable where the repulsion is stiff) of
    :func:`flow_dt`, each robot at most ``0.05 L`` per step (``L`` the shortest
    edge), steps that would touch a robot, an obstacle or a wall halved (the walls hold the robots as the env's
    do). Converged when the target error is below :data:`FLOW_TOL` of ``L``; stalled below a tenth of the slowest
    attraction at that error for 20 steps."""
    q0 = np.asarray(starts, dtype=np.float64)
    n = world.num_robots
    if q0.ndim != 3 or q0.shape[1:] != (n, 2):
        raise ValueError(f"starts has shape {q0.shape}: must be (B, {n}, 2)")
    if not np.all(np.isfinite(q0)):
        raise ValueError("starts: every position must be finite")
    bad = ~free_configurations(world, q0)
    if bad.any():
        raise ValueError(
            f"starts[{int(np.argmax(bad))}]: a robot touches another robot, an obstacle or a wall; starts must be "
            "collision free and inside the arena"
        )
    dt = flow_dt(world, k_f)
    length = world.shortest_edge
    tol = FLOW_TOL * length
    k_slow = min(k_f, world.goal_gain(k_f)) if world.goal is not None else k_f

    def grad(q: FloatArray) -> FloatArray:
        return 0.5 * world.gradient(k_f, q)

    def hess(q: FloatArray) -> FloatArray:
        return 0.5 * world.hessian(k_f, q)

    def converged(q: FloatArray) -> np.ndarray:
        return np.asarray(world.target_error(q) < tol)

    def free(q: FloatArray) -> np.ndarray:
        return free_configurations(world, q)

    return integrate_flow(
        grad,
        q0,
        converged_fn=converged,
        dt=dt,
        max_speed=0.05 * length / dt,
        max_steps=max_steps,
        stall_speed=0.1 * k_slow * tol,
        record_every=record_every,
        hess_fn=hess,
        free_fn=free,
    )


def free_configurations(world: FormationWorld, q: FloatArray) -> np.ndarray:
    """No robot touches another, an (inflated) obstacle or a wall, ``(B,)``."""
    return np.asarray((world.free_gap(q) > 0) & world.in_arena(q))


def start_box(world: FormationWorld) -> tuple[FloatArray, FloatArray]:
    """The arena, or the box of the obstacles, the goal slots and the shape grown by two shape extents."""
    if world.arena is not None:
        return np.asarray(world.arena[0], dtype=np.float64), np.asarray(world.arena[1], dtype=np.float64)
    pts = [world.slots, world.centers - world.inflated[:, None], world.centers + world.inflated[:, None]]
    allp = np.concatenate([p.reshape(-1, 2) for p in pts])
    extent = float(np.max(np.ptp(world.spec.desired, axis=0))) + 4 * world.spec.robot_radius
    return allp.min(axis=0) - 2 * extent, allp.max(axis=0) + 2 * extent


def world_starts(world: FormationWorld, count: int, rng: np.random.Generator, *, formed: bool = True) -> FloatArray:
    """``count`` collision-free starts in :func:`start_box`, ``(count, N, 2)``: the desired shape translated to a
    uniform point (``formed``, jittered by 1% of the shortest edge) or robots uniform in the box."""
    lo, hi = start_box(world)
    n = world.num_robots
    shape = np.asarray(world.spec.desired, dtype=np.float64)
    out = np.zeros((0, n, 2))
    for _ in range(1000):
        if out.shape[0] >= count:
            break
        m = max(4 * (count - out.shape[0]), 16)
        if formed:
            lo_c, hi_c = lo - shape.min(axis=0), hi - shape.max(axis=0)
            centre = rng.uniform(lo_c, np.maximum(hi_c, lo_c), size=(m, 1, 2))
            draw = centre + shape + rng.normal(0.0, 0.01 * world.shortest_edge, size=(m, n, 2))
        else:
            draw = rng.uniform(lo, hi, size=(m, n, 2))
        out = np.concatenate([out, draw[free_configurations(world, draw)]])
    if out.shape[0] < count:
        raise ValueError(
            f"formation world {world.name!r}: cannot place {n} robots clear of the obstacles in {lo}..{hi}"
        )
    return out[:count]


def flow_ends(world: FormationWorld, k_f: float, starts: FloatArray, max_steps: int = FLOW_STEPS) -> FloatArray:
    """The ends of the flow from ``starts`` that did not reach the target (stalled or unfinished)."""
    if len(starts) == 0:
        return starts
    result = world_flow(world, k_f, starts, max_steps=max_steps)
    return result.final[result.outcome != FlowOutcome.CONVERGED]


def world_clusters(world: FormationWorld) -> np.ndarray:
    """Cluster label of each obstacle (``(M,)``): the navigation auditor's connected components of "the repulsion
    zones of obstacles ``i`` and ``j`` intersect", for the formation's robots."""
    if world.centers.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    # a NavScene of the world's discs for the robots' radius and profile (its goal is not used by the clustering)
    far = world.centers.max(axis=0) + world.inflated.max() + np.sqrt(world.spec.repulsion.d) + 1.0
    scene = NavScene(
        goal=(float(far[0]), float(far[1])),
        repulsion=world.spec.repulsion,
        obstacles=tuple(
            Obstacle(center=(float(c[0]), float(c[1])), radius=float(r)) for c, r in zip(world.centers, world.radii)
        ),
        robot_radius=world.spec.robot_radius,
        name="world",
    )
    return np.asarray(cluster_labels(scene), dtype=np.int64)


@dataclass(frozen=True)
class WorldBasins(FormationBasins):
    """Outcome of the flow from ``starts`` ``(n, N, 2)``: ``outcome`` per start, Clopper-Pearson ``ci`` of the
    trapped fraction (not reaching the target), the ``final`` configurations."""

    final: FloatArray


@dataclass(frozen=True)
class WorldReport:
    """The audit of a :class:`FormationWorld` at gain ``k_f`` (``k_g = goal_ratio x k_f``)."""

    world: FormationWorld
    paper_bound: float
    goal_bound: float | None
    gain: float
    critical_points: tuple[WorldCriticalPoint, ...]
    clusters: np.ndarray
    seeds: int
    safe: SafeGain | None = None
    basins: WorldBasins | None = None

    @property
    def spurious_minima(self) -> int:
        return sum(p.spurious_minimum for p in self.critical_points)

    @property
    def minima(self) -> list[WorldCriticalPoint]:
        """The certified spurious minima, lowest ``phi_G`` first."""
        return [p for p in self.critical_points if p.spurious_minimum]

    @property
    def verdict(self) -> str:
        w = self.world
        head = (
            f"formation {w.name} ({w.task} task, {w.num_robots} robots, {w.centers.shape[0]} obstacles): "
            f"k_f={self.gain:.6g} ({self.gain / self.paper_bound:.4g} x bound (11) {self.paper_bound:.6g})"
        )
        if w.goal is not None:
            head += f", k_g={w.goal_gain(self.gain):.6g} (goal bound {self.goal_bound:.6g})"
        head += f"; {self.spurious_minima} certified spurious minima"
        if self.safe is not None and self.safe.bracket[0] == 0.0:
            head += f"; no spurious minimum at any gain tried (from {self.safe.gain:.6g})"
        elif self.safe is not None:
            head += f"; safe k_f {self.safe.gain:.6g} ({self.safe.gain / self.paper_bound:.4g} x bound (11))"
        if self.basins is not None:
            lo, hi = self.basins.ci
            head += (
                f"; trapped from {self.basins.fraction:.4f} [{lo:.4f}, {hi:.4f}] of {self.basins.samples} formed starts"
            )
        return head

    def to_dict(self) -> dict[str, Any]:
        w = self.world
        out: dict[str, Any] = {
            "scene": w.name,
            "kind": "formation-world",
            "task": w.task,
            "num_robots": w.num_robots,
            "num_obstacles": int(w.centers.shape[0]),
            "goal": None if w.goal is None else list(w.goal),
            "goal_ratio": w.goal_ratio,
            "paper_bound": self.paper_bound,
            "paper_gain": PAPER_GAIN_FACTOR * self.paper_bound,
            "gain": self.gain,
            "goal_gain": w.goal_gain(self.gain),
            "goal_bound": self.goal_bound,
            "seeds": self.seeds,
            "critical_points": [
                {**p.to_dict(), "clusters": sorted({int(self.clusters[o]) for o in p.obstacles})}
                for p in self.critical_points
            ],
            "spurious_minima": self.spurious_minima,
        }
        return with_gains_and_basins(out, self.safe, self.basins, self.verdict)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)


def world_bounds(world: FormationWorld) -> tuple[float, float | None]:
    """Bound (11) on ``k_f`` and, for the goal task, the goal bound on ``k_g`` at the paper ``k_f`` (with ``A``
    the number of obstacles, the paper's form)."""
    spec = world.spec
    bound = gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
    if world.goal is None:
        return bound, None
    goal = gain_bound_goal(spec.repulsion, spec.robot_radius, spec.degrees, PAPER_GAIN_FACTOR * bound, world.inflated)
    return bound, goal


def world_seeds(
    world: FormationWorld, k_f: float, seed: int, starts: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """``(starts, seeds)``: the seeding starts (:data:`SEED_COUNTS` formed and random, plus ``starts``) and the
    Newton seeds (those starts and the ends of the flow from them that did not reach the target)."""
    rng = np.random.default_rng(seed)
    formed, randoms = SEED_COUNTS
    parts = [world_starts(world, formed, rng), world_starts(world, randoms, rng, formed=False)]
    if starts is not None and len(starts):
        parts.append(np.asarray(starts, dtype=np.float64).reshape(-1, world.num_robots, 2))
    pool = np.concatenate(parts)
    return pool, np.concatenate([pool, flow_ends(world, k_f, pool)])


#: Rounds of :func:`safe_world_gain` (a bisection, then flows at its gain seeding the next).
SAFE_ROUNDS = 6


def safe_world_gain(
    world: FormationWorld,
    starts: FloatArray,
    seeds: FloatArray,
    *,
    known: dict[float, tuple[WorldCriticalPoint, ...]] | None = None,
    margin: float = 1.0,
) -> SafeGain:
    """The safe gain of ``world``: the shape auditor's bisection on certified spurious minima
    (:func:`~rantzer_envs.audit.formation_search.safe_formation_gain`, Newton from ``seeds`` ``(S, N, 2)`` and the
    continued minima), then the flow from ``starts`` at ``margin`` x that gain: where it stalls at a certified
    spurious minimum, its ends join the seeds and the bisection runs again (up to :data:`SAFE_ROUNDS` rounds). So
    at the returned gain (times ``margin``) no certified minimum is found and the flow from every start reaches
    the target, or stalls at no certified minimum (e.g. a degenerate point), or ``gain`` is ``inf``."""
    bound, _ = world_bounds(world)

    def solve(k: float, s: FloatArray) -> list[WorldCriticalPoint]:
        return solve_world_points(world, k, s)

    pool = np.asarray(seeds, dtype=np.float64)
    safe = safe_formation_gain(world.spec, bound, pool, known=known, solve=solve)
    for _ in range(SAFE_ROUNDS):
        if not np.isfinite(safe.gain):
            return safe
        k = margin * safe.gain
        ends = flow_ends(world, k, starts)
        if not len(ends) or not any(p.spurious_minimum for p in solve(k, ends)):
            return safe
        pool = np.concatenate([pool, ends])
        tried = dict(safe.tried)
        safe = safe_formation_gain(world.spec, bound, pool, known=known, solve=solve)
        safe.tried.update({g: v for g, v in tried.items() if g not in safe.tried})
    return safe


def audit_world(
    world: FormationWorld,
    gain: float | None = None,
    basins: int = 0,
    seed: int = 0,
    *,
    starts: FloatArray | None = None,
    safe_gain: bool = True,
    progress: bool = False,
) -> WorldReport:
    """Audit ``world`` at ``gain`` (default the paper gain, 1.1 x bound (11)): the critical points of ``phi_G``
    from the seeds of :func:`world_seeds`, the safe gain (the shape auditor's bisection on certified spurious
    minima over 0.01 ... 1000 x bound (11), each gain continuing the previous gain's minima) and, with
    ``basins > 0``, the trapped fraction of the flow from that many formed starts (Clopper-Pearson)."""
    bound, goal_bound = world_bounds(world)
    k_f = PAPER_GAIN_FACTOR * bound if gain is None else as_real(gain, "gain", minimum=0.0, strict=True)
    basins = as_int(basins, "basins", minimum=0)
    check_seed(seed)
    bar = AuditProgress(
        ["seeding flows", "critical points"] + (["safe gain"] if safe_gain else []) + (["basins"] if basins else []),
        enabled=progress,
    )
    pool, seeds = world_seeds(world, k_f, seed, starts)
    bar.advance()

    def solve(k: float, s: FloatArray) -> list[WorldCriticalPoint]:
        return solve_world_points(world, k, s)

    points = tuple(solve(k_f, seeds))
    bar.advance()
    safe = None
    if safe_gain:
        safe = safe_world_gain(world, pool, seeds, known={k_f: points})
        bar.advance()
    estimate = None
    if basins:
        rng = np.random.default_rng(seed + 1)
        b0 = world_starts(world, basins, rng)
        result = world_flow(world, k_f, b0)
        failed = int(np.sum(result.outcome != FlowOutcome.CONVERGED))
        estimate = WorldBasins(
            starts=b0, outcome=result.outcome, ci=clopper_pearson(failed, basins), final=result.final
        )
        bar.advance()
    bar.close()
    return WorldReport(
        world=world,
        paper_bound=bound,
        goal_bound=goal_bound,
        gain=k_f,
        critical_points=points,
        clusters=world_clusters(world),
        seeds=len(seeds),
        safe=safe,
        basins=estimate,
    )
