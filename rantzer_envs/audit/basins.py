"""Trapped fraction of a scene: uniform free starts, one batched flow, an exact binomial interval."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy.stats import beta as beta_dist

from rantzer_envs.audit.critical import CriticalPoint
from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.flows import navigation_flow
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.audit.merging import exact_outcomes, merged_outcomes
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.validation import as_int

#: Flow settings for basin estimates: linearly implicit steps stay accurate at this ``dt`` (checked
#: against scipy's LSODA in ``tests/audit/test_audit_basins.py``) and finish 10,000 starts in seconds.
BASIN_DT = 0.2
BASIN_MAX_STEPS = 3000


@dataclass(frozen=True)
class BasinEstimate:
    """Outcome of the flow from ``samples`` uniform free starts.

    Attributes
    ----------
    starts : ndarray, shape (n, 2)
    outcome : ndarray of int, shape (n,)
        :class:`~rantzer_envs.core.flow.FlowOutcome` codes; trapped = not converged.
    finals : ndarray, shape (n, 2)
    ci : (float, float)
        Clopper-Pearson 95% interval of the trapped fraction.
    """

    starts: FloatArray
    outcome: np.ndarray
    finals: FloatArray
    ci: tuple[float, float]

    @property
    def samples(self) -> int:
        """Number of starts."""
        return int(self.outcome.size)

    @property
    def trapped(self) -> np.ndarray:
        """Mask of starts that did not reach the goal, shape ``(n,)``."""
        return self.outcome != FlowOutcome.CONVERGED

    @property
    def fraction(self) -> float:
        """Trapped fraction."""
        return float(np.mean(self.trapped)) if self.samples else 0.0

    @property
    def stalled(self) -> int:
        """Starts that stopped away from the goal (at a spurious minimum, or a saddle)."""
        return int(np.sum(self.outcome == FlowOutcome.STALLED))

    @property
    def unfinished(self) -> int:
        """Starts still moving after the step budget."""
        return int(np.sum(self.outcome == FlowOutcome.UNFINISHED))


def check_seed(seed: object) -> int:
    """``seed`` as an int, or ``ValueError`` unless it is an integer ``>= 0``."""
    return as_int(seed, "seed", minimum=0)


def clopper_pearson(successes: int, trials: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial interval for ``successes / trials`` (``(0, 1)`` when ``trials == 0``)."""
    if trials <= 0:
        return (0.0, 1.0)
    alpha = 1.0 - level
    lo = 0.0 if successes == 0 else float(beta_dist.ppf(alpha / 2, successes, trials - successes + 1))
    hi = 1.0 if successes == trials else float(beta_dist.ppf(1 - alpha / 2, successes + 1, trials - successes))
    return (lo, hi)


def start_region(scene: NavScene) -> tuple[FloatArray, FloatArray]:
    """The arena's corners, or (no arena) the box around the goal, start and zones."""
    if scene.arena is not None:
        return np.asarray(scene.arena[0], dtype=np.float64), np.asarray(scene.arena[1], dtype=np.float64)
    from rantzer_envs.audit.critical import search_box

    return search_box(scene)


def sample_free_starts(
    scene: NavScene, count: int, rng: np.random.Generator, *, field: SceneField | None = None
) -> FloatArray:
    """``count`` points uniform in free space inside the arena (rejection sampling), shape ``(count, 2)``.

    ``field`` (a field of ``scene``, typically indexed) decides what is free; the draws are the same.
    """
    lo, hi = start_region(scene)
    test = SceneField(scene) if field is None else field
    out = np.zeros((0, 2))
    while out.shape[0] < count:
        draw = rng.uniform(lo, hi, size=(max(2 * (count - out.shape[0]), 16), 2))
        out = np.concatenate([out, draw[test.free(draw)]])
    return out[:count]


def estimate_basins(
    scene: NavScene,
    k_a: float,
    samples: int,
    seed: int = 0,
    *,
    dt: float = BASIN_DT,
    max_steps: int | None = None,
    field: SceneField | None = None,
    merge: bool = True,
    critical: Sequence[CriticalPoint] | None = None,
) -> BasinEstimate:
    """Integrate the flow from ``samples`` seeded uniform free starts in one batch.

    Starts that stall are integrated once more from where they stopped with ``RETRY_PATIENCE``: the
    flow's stall test also fires near saddles, whose stable manifolds attract only a null set. The
    step budget defaults to three times the time the attraction needs to bring the farthest start
    within the goal tolerance (``ln(L / 0.05) / (2 k_a)`` plus the travel time), at least
    ``BASIN_MAX_STEPS``, at most 20,000. ``field`` (a field of ``scene``; default: indexed, each point
    sees only the obstacles whose zones reach it) evaluates the potential.

    With ``merge`` (the default) a start stops where its step enters a cell (side ``MERGE_CELL``) that
    the track of another start passed through, and takes that start's outcome and final state
    (:mod:`rantzer_envs.audit.merging`); a merged start that joined within two cells of the track of a
    start with another outcome (the goal, a stall at another place, unfinished) is integrated exactly from
    where it stopped. Nothing merges within ``AVOID_RADIUS`` of the points ``avoid`` ``(K, 2)`` (pass the
    saddles, whose stable manifolds separate the basins). ``merge=False``: every start is integrated on
    its own (see docs/theory.md, "Auditing by clusters").
    """
    samples = as_int(samples, "basins", minimum=1)
    check_seed(seed)
    if field is None:
        field = AuditGeometry.of(scene).field
    starts = sample_free_starts(scene, int(samples), np.random.default_rng(seed), field=field)
    lo, hi = start_region(scene)
    if max_steps is None:
        span = float(np.linalg.norm(hi - lo))
        horizon = np.log(max(span, 0.1) / 0.05) / (2.0 * k_a) + 2.0 * span
        max_steps = int(np.clip(3.0 * horizon / dt, BASIN_MAX_STEPS, 20_000))
    flow = partial(navigation_flow, scene, k_a, dt=dt, max_steps=max_steps, field=field)
    if merge:
        if critical is None:
            from rantzer_envs.audit.critical import find_critical_points

            critical = find_critical_points(scene, k_a, geometry=AuditGeometry.of(scene))
        # a saddle can separate basins only when one of its sides can descend to a spurious minimum
        lowest = min((p.phi for p in critical if p.spurious_minimum), default=np.inf)
        saddles = np.array([p.q for p in critical if p.kind == "saddle" and p.phi > lowest]).reshape(-1, 2)
        points = np.array([p.q for p in critical]).reshape(-1, 2)
        outcome, finals = merged_outcomes(flow, field, k_a, starts, (lo, hi), dt=dt, saddles=saddles, critical=points)
    else:
        outcome, finals = exact_outcomes(flow, starts)
    trapped = int(np.sum(outcome != FlowOutcome.CONVERGED))
    return BasinEstimate(starts=starts, outcome=outcome, finals=finals, ci=clopper_pearson(trapped, int(samples)))
