"""Theorem 7 on trial: a search for formations where controller (8) above bound (11) has a certified spurious
minimum with a basin of positive measure (docs/theory.md, "Formations").

Every formation searched satisfies the theorem's assumptions as :class:`FormationSpec` checks them (connected
graph, consistent offsets, repulsion inactive at ``Phi``). Families (:func:`trial_families`): swaps on lines and
antipodal circles (rings, the shape turned by pi) for ``N = 2..8``; lines, triangles and squares with a robot on
the wrong side; the same shapes and grids made dense (nearest spacing ``s`` times the repulsion zone,
``s`` in :data:`DENSE_FACTORS`); random connected graphs (the ``random`` preset's seeds, and dense copies). At
each gain (``GAIN_FACTORS`` x bound (11)) the seeds are the structured starts of every spec, the stalled ends of
the flow from them and from random configurations, and Newton classifies what they reach.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rantzer_envs.audit.formation import sample_configurations
from rantzer_envs.audit.formation_critical import FormationCriticalPoint
from rantzer_envs.audit.formation_search import (
    MinimumBasin,
    minimum_basin,
    safe_formation_gain,
    search_critical_points,
    structured_starts,
)
from rantzer_envs.core.bounds import gain_bound_formation
from rantzer_envs.scenes import formations as fp
from rantzer_envs.scenes.model import FormationSpec

#: Gains tried, as multiples of bound (11).
GAIN_FACTORS = (1.1, 10.0, 100.0)
#: Nearest spacing of the dense shapes, in repulsion zones ``sqrt(d + 4 r_a^2)``.
DENSE_FACTORS = (1.0, 1.05, 1.25, 1.5)


def _scaled(spec: FormationSpec, spacing: float, name: str) -> FormationSpec:
    """``spec``'s shape and graph scaled so its nearest pair is ``spacing`` apart (generic robots and repulsion)."""
    p = np.asarray(spec.desired, dtype=np.float64)
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.where(np.eye(len(p), dtype=bool), np.inf, 0.0)
    # a hair above the zone: at exactly the zone rounding may put a pair inside it
    return fp.from_positions(name, p * (spacing * (1 + 1e-9) / float(np.min(d))), list(spec.edges))


def _ring(n: int) -> FormationSpec:
    ang = 2 * np.pi * np.arange(n) / n + np.pi / 2
    radius = fp.SPACING / (2 * np.sin(np.pi / n))
    return fp.from_positions(
        f"ring-{n}", radius * np.stack([np.cos(ang), np.sin(ang)], 1), [(k, (k + 1) % n) for k in range(n)]
    )


def trial_families(quick: bool = False) -> Iterator[tuple[str, FormationSpec]]:
    """``(family, spec)`` pairs searched; ``quick``: N up to 4, the densest factor only, one random seed."""
    top = 4 if quick else 8
    dense = DENSE_FACTORS[:1] if quick else DENSE_FACTORS
    seeds = range(1) if quick else range(10)
    zone = fp.ZONE_RADIUS
    for n in range(2, top + 1):
        yield "swap-line", fp.line(n)
    for n in range(3, top + 1):
        yield "antipodal-ring", _ring(n)
    base = {"line-3": fp.line(3), "triangle": fp.triangle(), "square": fp.square()}
    for spec in base.values():
        yield "wrong-side", spec
    shapes = dict(base)
    shapes.update({f"ring-{n}": _ring(n) for n in range(5, top + 1)})
    shapes.update({f"grid-{n}": fp.grid(n) for n in (4, 6, 9) if n <= max(top, 4) + 5 * (not quick)})
    for name, spec in shapes.items():
        for s in dense:
            yield f"dense x{s:g}", _scaled(spec, s * zone, f"{name}-dense{s:g}")
    for n in range(3, top + 1):
        for seed in seeds:
            spec = fp.random_formation(n, seed)
            yield "random-graph", spec
            yield f"random-graph dense x{dense[0]:g}", _scaled(spec, dense[0] * zone, f"random-{n}-{seed}-dense")


@dataclass(frozen=True)
class TrialFinding:
    """A certified spurious minimum: the spec, the gain, the point and its basin."""

    family: str
    spec: FormationSpec
    factor: float
    gain: float
    point: FormationCriticalPoint
    basin: MinimumBasin
    safe_gain: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON mapping."""
        return {
            "family": self.family,
            "scene": self.spec.name,
            "num_robots": self.spec.num_robots,
            "edges": [list(e) for e in self.spec.edges],
            "offsets": [list(c) for c in self.spec.offsets],
            "factor": self.factor,
            "gain": self.gain,
            "minimum": self.point.to_dict(),
            "basin_radius": self.basin.radius,
            "basin_samples": self.basin.samples,
            "basin_trapped": self.basin.trapped,
            "basin_ci": list(self.basin.ci),
            "safe_gain": self.safe_gain,
            "safe_gain_factor": self.safe_gain * self.factor / self.gain,
        }


@dataclass(frozen=True)
class TrialSummary:
    """What was searched and what was found."""

    specs: int
    gains: tuple[float, ...]
    families: dict[str, int]
    starts: int
    critical_points: dict[str, int]
    findings: list[TrialFinding] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The JSON mapping."""
        return {
            "specs": self.specs,
            "gain_factors": list(self.gains),
            "families": self.families,
            "starts": self.starts,
            "critical_points": self.critical_points,
            "counterexamples": [f.to_dict() for f in self.findings],
        }


def run_trial(quick: bool = False, random_starts: int = 16, seed: int = 0) -> TrialSummary:
    """Search every family at every gain of :data:`GAIN_FACTORS`; each certified spurious minimum gets its basin."""
    families: dict[str, int] = {}
    kinds: dict[str, int] = {}
    findings: list[TrialFinding] = []
    total_starts = 0
    specs = 0
    for family, spec in trial_families(quick):
        specs += 1
        families[family] = families.get(family, 0) + 1
        starts, _ = structured_starts(spec, seed)
        rand = sample_configurations(spec, random_starts, np.random.default_rng(seed))
        starts = np.concatenate([starts, rand])
        total_starts += len(starts) * len(GAIN_FACTORS)
        bound = gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
        safe: float | None = None
        for factor in GAIN_FACTORS:
            k_f = factor * bound
            for p in search_critical_points(spec, k_f, starts):
                key = "spurious minimum" if p.spurious_minimum else ("formation" if p.at_formation else p.kind)
                kinds[key] = kinds.get(key, 0) + 1
                if p.spurious_minimum:
                    if safe is None:  # how far up the gain the minima survive (continued by Newton)
                        safe = safe_formation_gain(spec, bound, np.concatenate([starts, p.q[None]])).gain
                    basin = minimum_basin(spec, k_f, p, seed=seed)
                    findings.append(TrialFinding(family, spec, factor, k_f, p, basin, safe))
    return TrialSummary(
        specs=specs,
        gains=GAIN_FACTORS,
        families=families,
        starts=total_starts,
        critical_points=kinds,
        findings=findings,
    )
