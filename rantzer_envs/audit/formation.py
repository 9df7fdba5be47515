"""Formation audit: bound (11) and the failure fraction of controller (8) (docs/theory.md, "Formations")."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from rantzer_envs.audit.basins import check_seed, clopper_pearson
from rantzer_envs.audit.flows import formation_flow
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


@dataclass(frozen=True)
class FormationReport:
    """Bound (11) of a formation and, optionally, how often controller (8) fails at the gain."""

    scene: str
    num_robots: int
    m2: float
    paper_bound: float
    gain: float
    basins: FormationBasins | None = None

    @property
    def verdict(self) -> str:
        """One line."""
        side = "above" if self.gain > self.paper_bound else "below"
        head = f"formation {self.scene}: k_f={self.gain:.6g} is {side} bound (11) {self.paper_bound:.6g}"
        if self.basins is None:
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
        }
        if self.basins is not None:
            out.update(
                trapped_fraction=self.basins.fraction,
                trapped_ci=list(self.basins.ci),
                samples=self.basins.samples,
                stalled=int(np.sum(self.basins.outcome == FlowOutcome.STALLED)),
                unfinished=int(np.sum(self.basins.outcome == FlowOutcome.UNFINISHED)),
            )
        out["verdict"] = self.verdict
        return out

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


def audit_formation(spec: FormationSpec, gain: float | None = None, basins: int = 0, seed: int = 0) -> FormationReport:
    """Bound (11) for ``spec`` and, with ``basins > 0``, the failure fraction of controller (8).

    The default gain is ``PAPER_GAIN_FACTOR`` (1.1) x bound (11). Steps of the flow are ``dt = 0.05`` with a
    speed cap of one tenth of the start box per unit time (the box sets the formation's length scale).
    """
    bound = gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)
    if gain is None:
        k_f = PAPER_GAIN_FACTOR * bound
    else:
        k_f = as_real(gain, "gain", minimum=0.0, strict=True)
    basins = as_int(basins, "basins", minimum=0)
    check_seed(seed)
    estimate = None
    if basins:
        starts = sample_configurations(spec, basins, np.random.default_rng(seed))
        lo, hi = start_box(spec)
        result = formation_flow(spec, k_f, starts, dt=0.05, max_speed=0.1 * float(np.max(hi - lo)))
        failed = int(np.sum(result.outcome != FlowOutcome.CONVERGED))
        estimate = FormationBasins(starts=starts, outcome=result.outcome, ci=clopper_pearson(failed, basins))
    return FormationReport(
        scene=spec.name,
        num_robots=spec.num_robots,
        m2=m2(spec.repulsion, spec.robot_radius),
        paper_bound=bound,
        gain=k_f,
        basins=estimate,
    )
