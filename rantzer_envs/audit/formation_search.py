"""Where a formation's critical points are looked for, the safe ``k_f`` and a spurious minimum's basin
(docs/theory.md, "Formations" and "Using the auditor").

Seeds of the Newton search (:mod:`rantzer_envs.audit.formation_critical`) are the structured starts of
:func:`structured_starts` (robots that must pass each other or pass between neighbours) and the stalled ends of
controller (8)'s flow from them and from random configurations. The safe gain is a bisection on certified
spurious minima, each gain's minima continued by Newton from the previous gain's as the navigation auditor follows
a minimum to its fold.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from rantzer_envs.audit.basins import clopper_pearson
from rantzer_envs.audit.flows import formation_flow
from rantzer_envs.audit.formation_critical import FormationCriticalPoint, merge_points, solve_critical_points
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import FormationSpec


class CertifiedPoint(Protocol):
    """What the safe-gain bisection reads of a critical point."""

    @property
    def q(self) -> FloatArray: ...

    @property
    def spurious_minimum(self) -> bool: ...


#: Relative jitter (of the shortest edge) added to structured starts to break their symmetry.
JITTER = 1e-3
#: Structured starts of each kind kept at most (large teams have many edges).
MAX_PER_KIND = 24
#: Relative precision of the safe-gain bisection.
GAIN_RTOL = 1e-2


def _shortest(spec: FormationSpec) -> float:
    return float(np.min(np.linalg.norm(spec.offset_array, axis=1)))


def _free(spec: FormationSpec, q: FloatArray) -> bool:
    d = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=-1) + np.where(np.eye(len(q), dtype=bool), np.inf, 0.0)
    return bool(np.min(d) > 2.0 * spec.robot_radius * (1.0 + 1e-6))


def structured_starts(spec: FormationSpec, seed: int = 0, limit: int | None = None) -> tuple[FloatArray, list[str]]:
    """Starts where decentralised potential fields are known to deadlock, ``(S, N, 2)``, with a label each.

    ``swap i-j``: the desired shape with robots ``i`` and ``j`` of an edge exchanged; ``rotated`` (the shape
    turned by pi: antipodal robots of a circle must all pass each other), ``mirror-x``, ``mirror-y``;
    ``permutation``: random relabellings; ``between i``: robot ``i`` on the midpoint of two of its neighbours and
    ``wrong-side i``: robot ``i`` reflected across the line through two of its neighbours. Each is jittered by
    :data:`JITTER` of the shortest edge; starts that overlap are dropped. ``limit``: at most that many, taken
    from the kinds in turn.
    """
    rng = np.random.default_rng(seed)
    p = np.asarray(spec.desired, dtype=np.float64)
    p = p - p.mean(axis=0)
    n = spec.num_robots
    found: list[tuple[str, FloatArray]] = []
    for i, j in spec.edges[:MAX_PER_KIND]:
        q = p.copy()
        q[[i, j]] = q[[j, i]]
        found.append((f"swap {i}-{j}", q))
    found += [("rotated", -p), ("mirror-x", p * np.array([-1.0, 1.0])), ("mirror-y", p * np.array([1.0, -1.0]))]
    for k in range(min(MAX_PER_KIND, max(2, n))):
        found.append((f"permutation {k}", p[rng.permutation(n)]))
    table = spec.table
    for i in range(n):
        nb = table.index[i, table.valid[i]]
        if nb.size < 2:
            continue
        j, k = int(nb[0]), int(nb[1])
        q = p.copy()
        q[i] = 0.5 * (p[j] + p[k])
        found.append((f"between {i}", q))
        axis = p[k] - p[j]
        axis = axis / max(float(np.linalg.norm(axis)), 1e-300)
        rel = p[i] - p[j]
        q = p.copy()
        q[i] = p[j] + 2.0 * float(rel @ axis) * axis - rel
        found.append((f"wrong-side {i}", q))
        if sum(lbl.startswith("wrong-side") for lbl, _ in found) >= MAX_PER_KIND:
            break
    if limit is not None and len(found) > limit:
        kinds: dict[str, list[tuple[str, FloatArray]]] = {}
        for item in found:
            kinds.setdefault(item[0].split(" ")[0], []).append(item)
        rounds = [
            item for group in zip(*(g + [None] * (len(found) - len(g)) for g in kinds.values())) for item in group
        ]
        found = [item for item in rounds if item is not None][:limit]
    scale = JITTER * _shortest(spec)
    starts, labels = [], []
    for label, q in found:
        q = q + rng.normal(0.0, scale, size=q.shape)
        if _free(spec, q):
            starts.append(q)
            labels.append(label)
    return np.asarray(starts, dtype=np.float64).reshape(-1, n, 2), labels


def flow_dt(spec: FormationSpec, k_f: float) -> float:
    """Step of the audit's flows: ``min(0.05, 1 / (2 k_f max |N_i|))``, so that an explicit step of the attraction
    (rate at most ``2 k_f max |N_i|`` in ``q' = -(1/2) grad phi``) stays stable at large gains. The flows scale
    their speed cap by ``0.05 / dt``: a step moves a robot at most as far as at ``dt = 0.05``."""
    return float(min(0.05, 1.0 / (2.0 * k_f * float(np.max(spec.degrees)))))


def flow_ends(spec: FormationSpec, k_f: float, starts: FloatArray, max_steps: int = 4000) -> FloatArray:
    """The ends of controller (8)'s flow from ``starts`` that did not reach ``Phi`` (stalled or unfinished)."""
    if len(starts) == 0:
        return starts
    span = float(np.max(np.ptp(starts.reshape(-1, 2), axis=0))) + _shortest(spec)
    dt = flow_dt(spec, k_f)
    result = formation_flow(spec, k_f, starts, dt=dt, max_speed=0.1 * span * 0.05 / dt, max_steps=max_steps)
    return result.final[result.outcome != FlowOutcome.CONVERGED]


def search_critical_points(
    spec: FormationSpec,
    k_f: float,
    starts: FloatArray,
    *,
    extra_seeds: FloatArray | None = None,
    max_steps: int = 4000,
) -> list[FormationCriticalPoint]:
    """Critical points from Newton seeded at ``starts`` ``(S, N, 2)``, at the stalled ends of the flow from them
    and at ``extra_seeds`` (e.g. minima of a nearby gain)."""
    seeds = [starts, flow_ends(spec, k_f, starts, max_steps)]
    if extra_seeds is not None and len(extra_seeds):
        seeds.append(np.asarray(extra_seeds, dtype=np.float64))
    return solve_critical_points(spec, k_f, np.concatenate(seeds))


@dataclass(frozen=True)
class SafeGain:
    """The safe ``k_f``: no certified spurious minimum found at or above ``gain``.

    ``bracket`` ``(lo, hi)``: the highest gain tried with a certified spurious minimum (0 if none) and ``gain``
    (``inf`` when every gain tried up to ``max_factor`` x bound (11) had one); ``tried`` maps each gain tried to
    its number of certified spurious minima.
    """

    gain: float
    bracket: tuple[float, float]
    tried: dict[float, int]

    def to_dict(self) -> dict[str, Any]:
        """The report's JSON fields ``safe_gain``, ``safe_gain_bracket`` and ``gains_tried``."""
        return {
            "safe_gain": self.gain,
            "safe_gain_bracket": list(self.bracket),
            "gains_tried": {f"{k:.6g}": v for k, v in sorted(self.tried.items())},
        }


def safe_formation_gain(
    spec: FormationSpec,
    bound: float,
    seeds: FloatArray,
    *,
    factors: tuple[float, ...] = (1e-2, 1e-1, 1.1, 10.0, 100.0, 1e3),
    known: Mapping[float, Sequence[CertifiedPoint]] | None = None,
    solve: Callable[[float, FloatArray], Sequence[CertifiedPoint]] | None = None,
) -> SafeGain:
    """Bisection on certified spurious minima between the gains ``factors`` x ``bound``.

    At each gain Newton starts from ``seeds`` ``(S, N, 2)`` (structured starts and stalled flow ends) and from the
    minima of the previous gain tried (continuation: a minimum that vanishes in a fold turns into a saddle or stops
    converging). ``known`` maps gains already searched to their critical points (used, not searched again). The
    largest scanned gain with a minimum (``lo``) and the next (``hi``) are bisected to :data:`GAIN_RTOL`. Like the
    navigation safe gain, it is the smallest gain above which no minimum is *found*. ``solve(k, seeds)``: the
    critical points at gain ``k`` (default :func:`solve_critical_points` of ``spec``; the world auditor passes its
    own, :mod:`rantzer_envs.audit.formation_world`).
    """
    n = spec.num_robots

    def default(k: float, s: FloatArray) -> Sequence[CertifiedPoint]:
        return solve_critical_points(spec, k, s)

    solver = default if solve is None else solve

    tried: dict[float, int] = {}
    minima: dict[float, FloatArray] = {}
    for k, pts in (known or {}).items():
        spurious = [p.q for p in pts if p.spurious_minimum]
        tried[k], minima[k] = len(spurious), np.asarray(spurious).reshape(-1, n, 2)

    def count(k: float, continued: FloatArray | None, fresh: bool = False) -> int:
        if fresh or k not in tried:
            extra = [seeds] if continued is None else [seeds, continued]
            points = solver(k, np.concatenate(extra))
            spurious = [p.q for p in points if p.spurious_minimum]
            if fresh and k in tried and not spurious:
                return 0
            tried[k], minima[k] = len(spurious), np.asarray(spurious).reshape(-1, n, 2)
        return tried[k]

    gains = sorted({f * bound for f in factors} | set(known or {}))
    previous: FloatArray | None = None
    for k in gains:
        count(k, previous)
        if len(minima[k]):
            previous = minima[k]
    trapped = [k for k in gains if tried[k] > 0]
    if not trapped:
        return SafeGain(gain=gains[0], bracket=(0.0, gains[0]), tried=tried)
    lo = max(trapped)
    while True:
        if lo == gains[-1]:
            return SafeGain(gain=float("inf"), bracket=(lo, float("inf")), tried=tried)
        hi = min(k for k in gains if k > lo)
        while hi - lo > GAIN_RTOL * hi:
            mid = float(np.sqrt(lo * hi)) if hi / lo > 4 else 0.5 * (lo + hi)
            if count(mid, minima[lo]):
                lo = mid
            else:
                hi = mid
        # hi was searched with minima continued from farther away: continue lo's from close by before accepting it
        if not count(hi, minima[lo], fresh=True):
            return SafeGain(gain=hi, bracket=(lo, hi), tried=tried)
        lo = hi


def continue_minimum(
    spec: FormationSpec, point: FormationCriticalPoint, k_from: float, k_to: float, steps: int = 16
) -> FormationCriticalPoint | None:
    """The spurious minimum ``point`` of gain ``k_from`` followed by Newton over ``steps`` geometric gains to
    ``k_to``; None when it stops converging or stops being a spurious minimum on the way (a fold)."""
    q = point.q[None]
    current: FormationCriticalPoint | None = point
    for k in np.geomspace(k_from, k_to, steps + 1)[1:]:
        found = [p for p in solve_critical_points(spec, float(k), q) if p.spurious_minimum]
        if not found:
            return None
        current = found[0]
        q = current.q[None]
    return current


@dataclass(frozen=True)
class MinimumBasin:
    """Flows from ``samples`` starts within ``radius`` of a spurious minimum: ``trapped`` of them stayed."""

    radius: float
    samples: int
    trapped: int
    ci: tuple[float, float]


def minimum_basin(
    spec: FormationSpec,
    k_f: float,
    point: FormationCriticalPoint,
    *,
    samples: int = 64,
    radius: float = 0.05,
    seed: int = 0,
) -> MinimumBasin:
    """A basin of positive measure: each robot displaced uniformly in a disc of ``radius`` x shortest edge
    around the minimum; the starts whose flow does not reach ``Phi`` are trapped (Clopper-Pearson interval).

    (A minimum with a positive definite Hessian on ``T^perp`` is asymptotically stable modulo translation, so its
    basin contains a neighbourhood; this measures it. The step resolves the stiffest eigenvalue.)"""
    rng = np.random.default_rng(seed)
    r = radius * _shortest(spec)
    n = spec.num_robots
    ang = rng.uniform(0.0, 2.0 * np.pi, size=(samples, n))
    rad = r * np.sqrt(rng.uniform(0.0, 1.0, size=(samples, n)))
    starts = point.q[None] + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=-1)
    keep = np.array([_free(spec, q) for q in starts], dtype=bool)
    starts = starts[keep]
    span = float(np.max(np.ptp(point.q, axis=0))) + _shortest(spec)
    dt = min(flow_dt(spec, k_f), 1.0 / float(point.eigenvalues[-1]))  # stable in the stiffest direction
    result = formation_flow(spec, k_f, starts, dt=dt, max_speed=0.1 * span * 0.05 / dt)
    trapped = int(np.sum(result.outcome != FlowOutcome.CONVERGED))
    return MinimumBasin(radius=r, samples=len(starts), trapped=trapped, ci=clopper_pearson(trapped, len(starts)))


__all__ = [
    "FormationCriticalPoint",
    "MinimumBasin",
    "SafeGain",
    "continue_minimum",
    "flow_ends",
    "merge_points",
    "minimum_basin",
    "safe_formation_gain",
    "search_critical_points",
    "structured_starts",
]
