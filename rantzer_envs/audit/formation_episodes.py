"""Episode generators of the formation bench suites ``formation-trap`` and ``formation-passage``, from the
formation auditor (docs/theory.md, "Formations" and "A formation sent to a goal").

Each generator returns :class:`FormationEpisode` records: plain data (the formation spec, the task, the start,
the obstacles, the arena, the goal, the gains) that ``formation_v1`` plays with :meth:`FormationEpisode.env_kwargs`
and :meth:`FormationEpisode.reset_options`. Every trapped start is verified: the flow of the analytic controller
at the paper gain stalls there, and Newton from where it stalls converges to a certified spurious minimum; and
the flow at the stored safe gain (the auditor's, for that formation and world) reaches the target, so
``analytic:k_f=safe`` succeeds there by construction (``k_f = safe_gain``, ``k_g = goal_ratio x safe_gain``).

* :func:`formation_trap_episodes`: starts in certified spurious basins at the paper gain, from the shape-task
  counterexamples ``trap-square`` and ``trap-random7`` (:func:`shape_trap_episodes`) and from goal tasks through a
  gap narrower than the team's safe passage (:func:`gap_trap_episodes`).
* :func:`formation_passage_episodes`: a team of ``N`` in ``4..8`` through a gap or an obstacle field to a goal,
  where the paper gain passes.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rantzer_envs.audit.flows import formation_flow
from rantzer_envs.audit.formation import audit_formation
from rantzer_envs.audit.formation_critical import solve_critical_points
from rantzer_envs.audit.formation_goal import free_configurations, safe_world_gain, world_bounds, world_flow
from rantzer_envs.audit.formation_search import flow_dt as shape_flow_dt
from rantzer_envs.audit.formation_world import FormationWorld, WorldCriticalPoint, solve_world_points
from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes import formations as fp
from rantzer_envs.scenes.model import FormationSpec, Point
from rantzer_envs.validation import as_int

#: The gain a start is verified at, in units of its stored safe gain: ``rantzer bench``'s ``analytic:safe`` plays
#: ``(1 + 0.1) x`` the auditor's safe gain (a flow just above a fold creeps past its ghost).
SAFE_MARGIN = 1.1
#: The presets' neighbour spacing ``L``.
SPACING_L = fp.SPACING
#: Flow steps when a start is verified.
VERIFY_STEPS = 12_000


@dataclass(frozen=True)
class FormationEpisode:
    """One bench episode of ``formation_v1``.

    Attributes
    ----------
    suite : str
        ``formation-trap`` or ``formation-passage``.
    name : str
        E.g. ``trap-square/0``, ``gap-trap/random-6-3``.
    spec : FormationSpec
        The formation (pass as ``formation=`` with ``shape="fixed"``).
    task : str
        ``shape`` or ``goal``.
    start : tuple of (x, y)
        ``N`` start positions.
    obstacles : tuple of (x, y, r)
        Circular obstacles, centre and radius (empty for the shape task).
    arena : ((xmin, ymin), (xmax, ymax))
        The walls.
    goal : (x, y) or None
        ``q*`` of the goal task.
    paper_gain, safe_gain : float
        ``k_f`` = 1.1 x bound (11), and the auditor's safe gain; the start is verified at :data:`SAFE_MARGIN` x
        ``safe_gain`` (``analytic:safe``'s gain). The goal gain is ``goal_ratio`` times ``k_f`` at every gain
        (:meth:`goal_gain`; 1: the env's default at the paper gain).
    goal_ratio : float
    trapped : bool
        The paper gain's flow stalls at a certified spurious minimum from ``start``.
    minimum : tuple of (x, y) or None
        That minimum (trapped episodes).
    """

    suite: str
    name: str
    spec: FormationSpec
    task: str
    start: tuple[Point, ...]
    obstacles: tuple[tuple[float, float, float], ...]
    arena: tuple[Point, Point]
    goal: Point | None
    paper_gain: float
    safe_gain: float
    goal_ratio: float
    trapped: bool
    minimum: tuple[Point, ...] | None = None

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``formation_v1.parallel_env`` / ``batched_env`` for this episode (the goal gain at
        the paper gain; an analytic policy at another gain passes ``goal_gain=goal_ratio x k_f`` itself)."""
        kwargs: dict[str, Any] = {
            "formation": self.spec,
            "shape": "fixed",
            "task": self.task,
            "scene": {
                "arena": [list(self.arena[0]), list(self.arena[1])],
                "obstacles": [{"center": [x, y], "radius": r} for x, y, r in self.obstacles],
            },
        }
        if self.task == "goal":
            kwargs.update(goal=self.goal, goal_gain=self.goal_ratio * self.paper_gain)
        return kwargs

    def reset_options(self) -> dict[str, Any]:
        """``reset(options=...)``: the start (and the goal)."""
        opts: dict[str, Any] = {"start": np.asarray(self.start, dtype=np.float64)}
        if self.goal is not None:
            opts["goal"] = np.asarray(self.goal, dtype=np.float64)
        return opts

    def goal_gain(self, k_f: float) -> float:
        """``k_g`` that goes with ``k_f`` (0 for the shape task)."""
        return self.goal_ratio * k_f if self.task == "goal" else 0.0

    def world(self) -> FormationWorld:
        """The auditor's :class:`~rantzer_envs.audit.formation_world.FormationWorld` of a goal-task episode."""
        if self.goal is None:
            raise ValueError(f"episode {self.name!r}: a shape-task episode has no obstacles; audit its spec")
        return FormationWorld(
            spec=self.spec,
            centers=np.array([(x, y) for x, y, _ in self.obstacles]).reshape(-1, 2),
            radii=np.array([r for _, _, r in self.obstacles]),
            arena=self.arena,
            goal=self.goal,
            goal_ratio=self.goal_ratio,
            name=self.name,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data (the spec as its name, edges and offsets)."""
        return {
            "suite": self.suite,
            "name": self.name,
            "formation": self.spec.name,
            "edges": [list(e) for e in self.spec.edges],
            "offsets": [list(c) for c in self.spec.offsets],
            "task": self.task,
            "start": [list(p) for p in self.start],
            "obstacles": [{"center": [x, y], "radius": r} for x, y, r in self.obstacles],
            "arena": [list(self.arena[0]), list(self.arena[1])],
            "goal": None if self.goal is None else list(self.goal),
            "paper_gain": self.paper_gain,
            "safe_gain": self.safe_gain,
            "goal_ratio": self.goal_ratio,
            "trapped": self.trapped,
            "minimum": None if self.minimum is None else [list(p) for p in self.minimum],
        }


def _points(q: FloatArray) -> tuple[Point, ...]:
    return tuple((float(x), float(y)) for x, y in np.asarray(q, dtype=np.float64))


# -- the shape task: the Theorem 7 counterexamples -------------------------------------------------------------


def _shape_converged(spec: FormationSpec, k_f: float, starts: FloatArray) -> tuple[np.ndarray, FloatArray]:
    span = float(np.max(np.ptp(starts.reshape(-1, 2), axis=0))) + float(
        np.min(np.linalg.norm(spec.offset_array, axis=1))
    )
    dt = shape_flow_dt(spec, k_f)
    result = formation_flow(spec, k_f, starts, dt=dt, max_speed=0.1 * span * 0.05 / dt, max_steps=VERIFY_STEPS)
    return result.outcome == FlowOutcome.CONVERGED, result.final


def shape_trap_episodes(
    preset: str, count: int, seed: int = 0, *, radius: float = 0.05, suite: str = "formation-trap"
) -> list[FormationEpisode]:
    """``count`` verified trapped starts of the shape-task preset ``preset`` (``trap-square``, ``trap-random7``):
    each robot displaced uniformly in a disc of ``radius`` x shortest edge around a certified spurious minimum of
    the paper gain (the auditor's, shifted to the arena's centre); kept when the paper gain's flow stalls at a
    certified spurious minimum (Newton from its end) and the flow at the stored safe gain reaches ``Phi``."""
    count = as_int(count, "count", minimum=0)
    spec = fp.formation_preset(preset)
    if spec.arena is None:
        raise ValueError(f"preset={preset!r}: needs an arena")
    report = audit_formation(spec, seed=seed)
    assert report.critical_points is not None and report.safe is not None
    minima = [p for p in report.critical_points if p.spurious_minimum]
    if not minima:
        raise ValueError(f"preset={preset!r}: the auditor finds no certified spurious minimum at the paper gain")
    if not math.isfinite(report.safe.gain):
        raise ValueError(f"preset={preset!r}: no safe gain up to 1000 x bound (11)")
    paper, safe = report.gain, report.safe.gain
    centre = 0.5 * (np.asarray(spec.arena[0]) + np.asarray(spec.arena[1]))
    rng = np.random.default_rng(seed)
    shortest = float(np.min(np.linalg.norm(spec.offset_array, axis=1)))
    out: list[FormationEpisode] = []
    for _round in range(20):
        if len(out) >= count:
            break
        m = 2 * (count - len(out)) + 4
        which = rng.integers(0, len(minima), size=m)
        ang = rng.uniform(0, 2 * np.pi, size=(m, spec.num_robots))
        rad = radius * shortest * np.sqrt(rng.uniform(0, 1, size=(m, spec.num_robots)))
        base = np.stack([minima[int(w)].q for w in which]) + centre
        starts = base + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=-1)
        d = np.linalg.norm(starts[:, :, None] - starts[:, None], axis=-1) + np.eye(spec.num_robots) * 1e9
        starts = starts[np.min(d, axis=(1, 2)) > 2 * spec.robot_radius * (1 + 1e-6)]
        ok_paper, ends = _shape_converged(spec, paper, starts)
        ok_safe, _ = _shape_converged(spec, SAFE_MARGIN * safe, starts)
        for k in np.flatnonzero(~ok_paper & ok_safe):
            found = [p for p in solve_critical_points(spec, paper, ends[k][None]) if p.spurious_minimum]
            if not found or len(out) >= count:
                continue
            out.append(
                FormationEpisode(
                    suite=suite,
                    name=f"{preset}/{len(out)}",
                    spec=spec,
                    task="shape",
                    start=_points(starts[k]),
                    obstacles=(),
                    arena=spec.arena,
                    goal=None,
                    paper_gain=paper,
                    safe_gain=safe,
                    goal_ratio=1.0,
                    trapped=True,
                    minimum=_points(found[0].q + centre),
                )
            )
    return out


# -- the goal task: a wall of discs with one gap -----------------------------------------------------------------


def gap_world(
    spec: FormationSpec,
    clearance: float,
    *,
    depth: float = 2.5,
    half_height: float | None = None,
    obstacle_radius: float = 0.5,
    clutter: int = 0,
    seed: int = 0,
    name: str | None = None,
) -> tuple[FormationWorld, FloatArray]:
    """A wall of overlapping discs across the arena at ``x = 0`` with one gap facing the team, the team's formed
    start ``depth`` to its left and the goal ``depth`` to its right; returns the world and the start ``(N, 2)``.

    The gap is sized by the shape's height ``h`` (the spread of its ``y``): its two flanking discs are centred
    at ``y = +-(h/2 + R_o + clearance x (Z - R_o))``, ``R_o = r_o + r_a`` and ``Z = sqrt(d + R_o^2)`` the
    robot-obstacle zone radius. ``clearance`` 0: the outermost robots touch the discs when the team passes in
    formation; ``1``: the team passes without entering a zone (its *safe passage*); in between the team passes
    in formation, but through the discs' repulsion. ``clutter`` random discs (radius ``0.3 r_o..0.6 r_o``) are
    added on either side, clear of the start, the goal and the corridor to the gap.
    """
    if not math.isfinite(clearance):
        raise ValueError(f"clearance={clearance!r}: must be a finite number")
    shape = np.asarray(spec.desired, dtype=np.float64)
    r_a = spec.robot_radius
    inflated = obstacle_radius + r_a
    zone = math.sqrt(spec.repulsion.d + inflated**2)
    lo, hi = shape.min(axis=0), shape.max(axis=0)
    mid_y = 0.5 * (lo[1] + hi[1])
    half = 0.5 * (hi[1] - lo[1])
    flank = half + inflated + clearance * (zone - inflated)
    if flank <= inflated:
        raise ValueError(
            f"clearance={clearance!r}: the gap ({2 * (flank - inflated):.6g} between the inflated discs) must let "
            "one robot pass: clearance > -(h/2) / (Z - R_o)"
        )
    width = 0.5 * (hi[0] - lo[0])
    height = half_height if half_height is not None else flank + 3.0 * obstacle_radius + half + 1.0
    x_half = depth + width + 1.0
    arena: tuple[Point, Point] = ((-x_half, -height), (x_half, height))
    ys: list[float] = []
    step = 2.0 * obstacle_radius + r_a  # disjoint discs whose inflated discs overlap: no robot passes between
    y = flank
    while y - obstacle_radius < height:
        ys += [y, -y]
        y += step
    centers = [(0.0, float(v)) for v in ys]
    radii = [obstacle_radius] * len(ys)
    start = shape - np.array([0.5 * (lo[0] + hi[0]), mid_y]) + np.array([-depth, 0.0])
    goal = (depth, 0.0)
    rng = np.random.default_rng(seed)
    tries = 0
    while clutter > 0 and tries < 2000:
        tries += 1
        r = float(rng.uniform(0.3, 0.6) * obstacle_radius)
        c = np.array([rng.uniform(-x_half + r, x_half - r), rng.uniform(-height + r, height - r)])
        if abs(c[0]) < obstacle_radius + r + 0.5 or abs(c[1]) < half + r + zone + 0.5:
            continue  # keep the corridor through the gap and the wall clear
        existing = np.asarray(centers, dtype=np.float64)
        if np.min(np.linalg.norm(existing - c, axis=1) - np.asarray(radii) - r) < 2 * zone:
            continue
        centers.append((float(c[0]), float(c[1])))
        radii.append(r)
        clutter -= 1
    world = FormationWorld(
        spec=spec,
        centers=np.asarray(centers),
        radii=np.asarray(radii),
        arena=arena,
        goal=goal,
        name=name or f"gap-{spec.name}",
    )
    return world, start


def _disc_for_gap(profile_d: float, r_a: float, half_gap: float, clearance: float) -> float:
    """Radius ``r_o`` of a disc centred ``half_gap`` from a robot's path with ``R_o + clearance (Z - R_o) =
    half_gap`` (``R_o = r_o + r_a``, ``Z = sqrt(d + R_o^2)``), by bisection (the left side grows with ``R_o``)."""
    lo, hi = 0.0, half_gap
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if mid + clearance * (math.sqrt(profile_d + mid * mid) - mid) < half_gap:
            lo = mid
        else:
            hi = mid
    return lo - r_a


def row_gap_world(
    spec: FormationSpec,
    clearance: float,
    *,
    depth: float = 1.0,
    goal_margin: float = 0.3,
    obstacle_radius: float = 0.5,
    goal_ratio: float = 1.0,
    name: str | None = None,
) -> tuple[FormationWorld, FloatArray]:
    """A wall of discs across the arena at ``x = 0`` with one narrow gap per row of the shape (robots with the same
    ``y``: a ``line``, the two rows of a ``grid``), the team's formed start ``depth`` to its left and the goal
    ``depth`` to its right; returns the world and the start ``(N, 2)``.

    Each row's path passes a gap whose flanking discs reach ``clearance`` of the way from contact to the edge of
    their repulsion zone: ``R_o + clearance (Z - R_o)`` from the path (``Z = sqrt(d + R_o^2)``). With
    ``clearance`` in ``(0, 1)`` the two zones overlap on the path (the navigation gap trap of docs/theory.md,
    "The gap trap", for every row at once): the team passes in formation, but only through both zones, a gap
    narrower than its safe passage (``clearance >= 1``). Discs between rows are sized to fit; the outer walls use
    ``obstacle_radius``. ``goal_ratio``: ``k_g / k_f`` of the world.
    """
    if not (math.isfinite(clearance) and clearance > 0):
        raise ValueError(f"clearance={clearance!r}: must be a finite number > 0")
    shape = np.asarray(spec.desired, dtype=np.float64)
    rows = np.unique(np.round(shape[:, 1], 9))
    r_a, d = spec.robot_radius, spec.repulsion.d
    centers: list[tuple[float, float]] = []
    radii: list[float] = []
    for a, b in itertools.pairwise(rows):
        r = _disc_for_gap(d, r_a, 0.5 * float(b - a), clearance)
        if r <= 0.05 * r_a:
            raise ValueError(
                f"formation={spec.name!r}: rows {a:.6g} and {b:.6g} are too close for a disc between their gaps"
            )
        centers.append((0.0, 0.5 * float(a + b)))
        radii.append(r)
    inflated = obstacle_radius + r_a
    offset = inflated + clearance * (math.sqrt(d + inflated**2) - inflated)
    lo, hi = shape.min(axis=0), shape.max(axis=0)
    height = float(max(abs(lo[1]), abs(hi[1]))) + offset + 3.0 * obstacle_radius + 1.0
    step = 2.0 * obstacle_radius + r_a  # disjoint discs whose inflated discs overlap: no robot passes between
    for sign, edge in ((1.0, float(rows[-1])), (-1.0, float(rows[0]))):
        y = edge + sign * offset
        while abs(y) - obstacle_radius < height:
            centers.append((0.0, y))
            radii.append(obstacle_radius)
            y += sign * step
    reach = max(math.sqrt(d + (r + r_a) ** 2) for r in radii)  # the wall's zones end at |x| = reach
    x_start = -reach - depth - float(hi[0])
    x_goal = reach + goal_margin - float(lo[0])
    x_half = max(-x_start + float(hi[0]), x_goal + float(hi[0])) + 1.0
    start = shape + np.array([x_start, 0.0])
    world = FormationWorld(
        spec=spec,
        centers=np.asarray(centers),
        radii=np.asarray(radii),
        arena=((-x_half, -height), (x_half, height)),
        goal=(x_goal, 0.0),
        goal_ratio=goal_ratio,
        name=name or f"row-gap-{spec.name}",
    )
    return world, start


def _world_episode(
    suite: str,
    name: str,
    world: FormationWorld,
    start: FloatArray,
    paper: float,
    safe: float,
    trapped: bool,
    minimum: WorldCriticalPoint | None,
) -> FormationEpisode:
    assert world.arena is not None and world.goal is not None
    return FormationEpisode(
        suite=suite,
        name=name,
        spec=world.spec,
        task=world.task,
        start=_points(start),
        obstacles=tuple((float(c[0]), float(c[1]), float(r)) for c, r in zip(world.centers, world.radii)),
        arena=world.arena,
        goal=world.goal,
        paper_gain=paper,
        safe_gain=safe,
        goal_ratio=world.goal_ratio,
        trapped=trapped,
        minimum=None if minimum is None else _points(minimum.q),
    )


def verify_world_start(
    world: FormationWorld, start: FloatArray, paper: float
) -> tuple[WorldCriticalPoint | None, float | None]:
    """``(minimum, safe_gain)`` of one start: the certified spurious minimum where the paper gain's flow stalls
    (None if it reaches the goal or stalls elsewhere), and the safe gain of the bisection seeded by the start,
    that minimum and the flow ends, kept only when the flow at :data:`SAFE_MARGIN` x it reaches the goal."""
    q0 = np.asarray(start, dtype=np.float64)[None]
    result = world_flow(world, paper, q0, max_steps=VERIFY_STEPS)
    if result.outcome[0] == FlowOutcome.CONVERGED:
        return None, None
    found = [p for p in solve_world_points(world, paper, result.final) if p.spurious_minimum]
    if not found:
        return None, None
    safe = safe_world_gain(
        world, q0, np.concatenate([q0, result.final]), known={paper: tuple(found)}, margin=SAFE_MARGIN
    )
    if not math.isfinite(safe.gain):
        return found[0], None
    check = world_flow(world, SAFE_MARGIN * safe.gain, q0, max_steps=VERIFY_STEPS)
    return found[0], (safe.gain if check.outcome[0] == FlowOutcome.CONVERGED else None)


#: Team shapes of the goal-task traps: rows of robots that pass a row of gaps in formation.
TRAP_SHAPES = ("line", "grid")


def gap_trap_episodes(
    count: int,
    seed: int = 0,
    *,
    sizes: tuple[int, ...] = (4, 5, 6, 7, 8),
    clearance: tuple[float, float] = (0.05, 0.15),
    goal_ratio: float = 0.1,
    obstacle_radius: float = 0.2,
    accept: Callable[[FormationEpisode], bool] | None = None,
    suite: str = "formation-trap",
) -> list[FormationEpisode]:
    """``count`` verified trapped goal-task episodes: a ``line`` or ``grid`` team of ``N`` in ``sizes`` sent
    through the row of gaps of :func:`row_gap_world` (``clearance`` uniform in the given range: every gap
    narrower than the team's safe passage; ``goal_ratio`` ``k_g / k_f``; discs of ``obstacle_radius``), the
    start ``0.5..1.5 L`` before the wall's zones and jittered by ``0.02 L``; kept when :func:`verify_world_start`
    certifies the trap and the safe gain, and ``accept(episode)`` (e.g. a rollout in the env) holds."""
    count = as_int(count, "count", minimum=0)
    rng = np.random.default_rng(seed)
    out: list[FormationEpisode] = []
    for _ in range(20 * count + 10):
        if len(out) >= count:
            break
        n = int(sizes[int(rng.integers(0, len(sizes)))])
        kind = TRAP_SHAPES[int(rng.integers(0, len(TRAP_SHAPES)))]
        spec = fp.line(n) if kind == "line" else fp.grid(n)
        cl = float(rng.uniform(*clearance))
        world, start = row_gap_world(
            spec,
            cl,
            depth=float(rng.uniform(0.5, 1.5)),
            goal_ratio=goal_ratio,
            obstacle_radius=obstacle_radius,
            name=f"gap-trap-{kind}{n}",
        )
        start = start + rng.normal(0.0, 0.02 * SPACING_L, size=start.shape)
        if not free_configurations(world, start[None])[0]:
            continue
        bound, _ = world_bounds(world)
        paper = PAPER_GAIN_FACTOR * bound
        minimum, safe = verify_world_start(world, start, paper)
        if minimum is None or safe is None:
            continue
        episode = _world_episode(suite, f"gap-trap/{kind}{n}-{len(out)}", world, start, paper, safe, True, minimum)
        if accept is None or accept(episode):
            out.append(episode)
    return out


def formation_trap_episodes(count: int, seed: int = 0) -> list[FormationEpisode]:
    """The ``formation-trap`` suite: ``count`` episodes, a third from each of ``trap-square``, ``trap-random7``
    (shape task) and gap traps (goal task, :func:`gap_trap_episodes`), every start verified."""
    count = as_int(count, "count", minimum=0)
    thirds = [count // 3 + (1 if i < count % 3 else 0) for i in range(3)]
    return (
        shape_trap_episodes("trap-square", thirds[0], seed)
        + shape_trap_episodes("trap-random7", thirds[1], seed)
        + gap_trap_episodes(thirds[2], seed)
    )


def formation_passage_episodes(
    count: int, seed: int = 0, *, sizes: tuple[int, ...] = (4, 5, 6, 7, 8), clutter: int = 6
) -> list[FormationEpisode]:
    """The ``formation-passage`` suite: ``count`` goal-task episodes, random teams of ``N`` in ``sizes`` through
    the gap of :func:`gap_world` wide enough for their safe passage (``clearance`` 1.5 to 3) among ``clutter``
    random discs, kept when the flow at the paper gain reaches the goal (so the suite measures the policy, not
    a trap); ``safe_gain`` is the paper gain there."""
    count = as_int(count, "count", minimum=0)
    rng = np.random.default_rng(seed)
    out: list[FormationEpisode] = []
    tries = 0
    while len(out) < count and tries < 20 * count + 10:
        tries += 1
        n = int(sizes[int(rng.integers(0, len(sizes)))])
        k = int(rng.integers(0, 2**31 - 1))
        spec = fp.random_formation(n, k)
        world, start = gap_world(
            spec, float(rng.uniform(1.5, 3.0)), clutter=clutter, seed=k, name=f"gap-passage-{n}-{k}"
        )
        if not free_configurations(world, start[None])[0]:
            continue
        bound, _ = world_bounds(world)
        paper = PAPER_GAIN_FACTOR * bound
        result = world_flow(world, paper, start[None], max_steps=VERIFY_STEPS)
        if result.outcome[0] != FlowOutcome.CONVERGED:
            continue
        out.append(
            _world_episode("formation-passage", f"passage/random-{n}-{k}", world, start, paper, paper, False, None)
        )
    return out


__all__ = [
    "FormationEpisode",
    "formation_passage_episodes",
    "formation_trap_episodes",
    "gap_trap_episodes",
    "gap_world",
    "shape_trap_episodes",
    "verify_world_start",
]
