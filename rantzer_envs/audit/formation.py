"""Formation audit: bound (11), the critical points of ``phi`` modulo translation, the safe ``k_f`` and the failure
fraction of controller (8) (docs/theory.md, "Formations" and "Using the auditor")."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from rantzer_envs.audit.basins import check_seed, clopper_pearson
from rantzer_envs.audit.flows import formation_flow
from rantzer_envs.audit.formation_critical import FormationCriticalPoint, solve_critical_points
from rantzer_envs.audit.formation_search import SafeGain, flow_dt, flow_ends, safe_formation_gain, structured_starts
from rantzer_envs.audit.progress import AuditProgress
from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_formation, m2
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import FormationSpec
from rantzer_envs.validation import as_int, as_real


@dataclass(frozen=True)
class FormationBasins:
    """Outcome of controller (8) from random initial configurations ``starts`` ``(n, N, 2)``."""

    starts: FloatArray
    outcome: np.ndarray
    ci: tuple[float, float]

    @property
    def samples(self) -> int:
        """Number of initial configurations."""
        return int(self.outcome.size)

    @property
    def fraction(self) -> float:
        """Fraction that did not reach the formation ``Phi``."""
        return float(np.mean(self.outcome != FlowOutcome.CONVERGED)) if self.samples else 0.0

    def to_dict(self) -> dict[str, Any]:
        """The report's JSON fields ``trapped_fraction``, ``trapped_ci``, ``samples``, ``stalled``, ``unfinished``."""
        return {
            "trapped_fraction": self.fraction,
            "trapped_ci": list(self.ci),
            "samples": self.samples,
            "stalled": int(np.sum(self.outcome == FlowOutcome.STALLED)),
            "unfinished": int(np.sum(self.outcome == FlowOutcome.UNFINISHED)),
        }


def with_gains_and_basins(
    out: dict[str, Any], safe: SafeGain | None, basins: FormationBasins | None, verdict: str
) -> dict[str, Any]:
    """A formation report's JSON mapping ``out`` completed by the safe gain's and the basins' fields (those
    measured) and the ``verdict``, last."""
    if safe is not None:
        out.update(safe.to_dict())
    if basins is not None:
        out.update(basins.to_dict())
    out["verdict"] = verdict
    return out


@dataclass(frozen=True)
class FormationReport:
    """Bound (11) of a formation and, optionally, how often controller (8) fails at the gain."""

    scene: str
    num_robots: int
    m2: float
    paper_bound: float
    gain: float
    basins: FormationBasins | None = None
    critical_points: tuple[FormationCriticalPoint, ...] | None = None
    safe: SafeGain | None = None
    seeds: int = 0

    @property
    def spurious_minima(self) -> int:
        """Certified spurious minima found at ``gain``."""
        return sum(p.spurious_minimum for p in self.critical_points or ())

    @property
    def verdict(self) -> str:
        """One line."""
        side = "above" if self.gain > self.paper_bound else "below"
        head = f"formation {self.scene}: k_f={self.gain:.6g} is {side} bound (11) {self.paper_bound:.6g}"
        if self.critical_points is not None:
            head += f"; {self.spurious_minima} certified spurious minima"
        if self.safe is not None and self.safe.bracket[0] == 0.0:
            head += f"; no spurious minimum at any gain tried (from {self.safe.gain:.6g})"
        elif self.safe is not None:
            head += f"; safe k_f {self.safe.gain:.6g} ({self.safe.gain / self.paper_bound:.4g} x bound (11))"
        if self.basins is None:
            if self.critical_points is not None:
                return head
            return head + " (run with basins to measure failures; the bound rules out maxima, not minima)"
        lo, hi = self.basins.ci
        return head + (
            f"; controller (8) fails from {self.basins.fraction:.4f} [{lo:.4f}, {hi:.4f}] of "
            f"{self.basins.samples} random configurations"
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON mapping."""
        out: dict[str, Any] = {
            "scene": self.scene,
            "kind": "formation",
            "num_robots": self.num_robots,
            "m2": self.m2,
            "paper_bound": self.paper_bound,
            "gain": self.gain,
            "paper_gain": PAPER_GAIN_FACTOR * self.paper_bound,
        }
        if self.critical_points is not None:
            out.update(
                critical_points=[p.to_dict() for p in self.critical_points],
                spurious_minima=self.spurious_minima,
                seeds=self.seeds,
            )
        return with_gains_and_basins(out, self.safe, self.basins, self.verdict)

    def to_json(self, indent: int | None = 2) -> str:
        """``to_dict`` as JSON text."""
        return json.dumps(self.to_dict(), indent=indent)


def start_box(spec: FormationSpec) -> tuple[FloatArray, FloatArray]:
    """The arena, or a box three times the desired formation's extent around its centre."""
    if spec.arena is not None:
        return np.asarray(spec.arena[0], dtype=np.float64), np.asarray(spec.arena[1], dtype=np.float64)
    extent = float(np.max(np.ptp(spec.desired, axis=0))) + 4 * spec.robot_radius
    return np.full(2, -1.5 * extent), np.full(2, 1.5 * extent)


def sample_configurations(spec: FormationSpec, count: int, rng: np.random.Generator) -> FloatArray:
    """``count`` collision-free configurations, robots uniform in :func:`start_box`, ``(count, N, 2)``."""
    lo, hi = start_box(spec)
    n = spec.num_robots
    out = np.zeros((0, n, 2))
    for _ in range(1000):
        if out.shape[0] >= count:
            break
        draw = rng.uniform(lo, hi, size=(max(2 * (count - out.shape[0]), 16), n, 2))
        diff = draw[:, :, None, :] - draw[:, None, :, :]
        dist = np.linalg.norm(diff, axis=-1) + np.where(np.eye(n, dtype=bool), np.inf, 0.0)
        out = np.concatenate([out, draw[np.all(dist > 2 * spec.robot_radius, axis=(1, 2))]])
    if out.shape[0] < count:
        raise ValueError(f"formation {spec.name!r}: cannot place {n} robots without overlap in {lo}..{hi}")
    return out[:count]


#: Structured starts and random configurations seeding the critical-point search, by team size (N <= 16, larger).
SEED_BUDGET = ((16, 64, 32), (10_000, 16, 8))
#: Flow steps of the seeding flows, by team size as :data:`SEED_BUDGET`.
FLOW_STEPS = ((16, 4000), (10_000, 1500))


def _budget(table: tuple[tuple[int, ...], ...], n: int) -> tuple[int, ...]:
    return next(row[1:] for row in table if n <= row[0])


def audit_formation(
    spec: FormationSpec,
    gain: float | None = None,
    basins: int = 0,
    seed: int = 0,
    *,
    critical: bool = True,
    safe_gain: bool = True,
    progress: bool = False,
) -> FormationReport:
    """Bound (11) for ``spec``, the critical points of ``phi`` at the gain, the safe ``k_f`` and, with
    ``basins > 0``, the failure fraction of controller (8) from random configurations.

    The default gain is ``PAPER_GAIN_FACTOR`` (1.1) x bound (11). Steps of the flow are ``dt = 0.05`` (smaller at
    large gains, :func:`rantzer_envs.audit.formation_search.flow_dt`) with a speed cap of one tenth of the start
    box per unit time (per ``0.05`` of time at a smaller step) (the box sets the formation's length scale).
    Critical points: Newton from the structured starts, random configurations and the stalled ends of the flow
    from both (at most :data:`SEED_BUDGET`); the safe gain is a bisection on certified spurious minima whose
    gains reuse these seeds and continue the minima of the previous gain (no new flows).
    """
    bound = gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
    if gain is None:
        k_f = PAPER_GAIN_FACTOR * bound
    else:
        k_f = as_real(gain, "gain", minimum=0.0, strict=True)
    basins = as_int(basins, "basins", minimum=0)
    check_seed(seed)
    bar = AuditProgress(
        (["seeding flows", "critical points"] if critical else [])
        + (["safe gain"] if critical and safe_gain else [])
        + (["basins"] if basins else []),
        enabled=progress,
    )
    points: tuple[FormationCriticalPoint, ...] | None = None
    safe: SafeGain | None = None
    num_seeds = 0
    if critical:
        n_struct, n_random = _budget(SEED_BUDGET, spec.num_robots)
        (steps,) = _budget(FLOW_STEPS, spec.num_robots)
        structured, _ = structured_starts(spec, seed, limit=n_struct)
        randoms = sample_configurations(spec, n_random, np.random.default_rng(seed))
        starts = np.concatenate([structured, randoms])
        seeds = np.concatenate([starts, flow_ends(spec, k_f, starts, max_steps=steps)])
        num_seeds = len(seeds)
        bar.advance()
        points = tuple(solve_critical_points(spec, k_f, seeds))
        bar.advance()
        if safe_gain:
            safe = safe_formation_gain(spec, bound, seeds, known={k_f: points})
            bar.advance()
    estimate = None
    if basins:
        starts = sample_configurations(spec, basins, np.random.default_rng(seed))
        lo, hi = start_box(spec)
        dt = flow_dt(spec, k_f)
        result = formation_flow(spec, k_f, starts, dt=dt, max_speed=0.1 * float(np.max(hi - lo)) * 0.05 / dt)
        failed = int(np.sum(result.outcome != FlowOutcome.CONVERGED))
        estimate = FormationBasins(starts=starts, outcome=result.outcome, ci=clopper_pearson(failed, basins))
        bar.advance()
    bar.close()
    return FormationReport(
        scene=spec.name,
        num_robots=spec.num_robots,
        m2=m2(spec.repulsion, spec.robot_radius),
        paper_bound=bound,
        gain=k_f,
        basins=estimate,
        critical_points=points,
        safe=safe,
        seeds=num_seeds,
    )
