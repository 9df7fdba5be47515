"""Trapped fraction of a scene: uniform free starts, one batched flow, an exact binomial interval."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import beta as beta_dist

from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.flows import navigation_flow
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.validation import as_int

#: Flow settings for basin estimates: linearly implicit steps stay accurate at this ``dt`` (checked
#: against scipy's LSODA in ``tests/audit/test_audit_basins.py``) and finish 10,000 starts in seconds.
BASIN_DT = 0.2
BASIN_MAX_STEPS = 3000
#: Patience (steps) of the second pass over stalled starts: a start that slowed down near a saddle
#: (close to its stable manifold) gets this long to leave on its own side before it counts as trapped.
RETRY_PATIENCE = 400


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
) -> BasinEstimate:
    """Integrate the flow from ``samples`` seeded uniform free starts in one batch.

    Starts that stall are integrated once more from where they stopped with ``RETRY_PATIENCE``: the
    flow's stall test also fires near saddles, whose stable manifolds attract only a null set. The
    step budget defaults to three times the time the attraction needs to bring the farthest start
    within the goal tolerance (``ln(L / 0.05) / (2 k_a)`` plus the travel time), at least
    ``BASIN_MAX_STEPS``, at most 20,000. ``field`` (a field of ``scene``; default: indexed, each point
    sees only the obstacles whose zones reach it) evaluates the potential.
    """
    samples = as_int(samples, "basins", minimum=1)
    check_seed(seed)
    if field is None:
        from rantzer_envs.audit.geometry import AuditGeometry

        field = AuditGeometry.of(scene).field
    starts = sample_free_starts(scene, int(samples), np.random.default_rng(seed), field=field)
    if max_steps is None:
        lo, hi = start_region(scene)
        span = float(np.linalg.norm(hi - lo))
        horizon = np.log(max(span, 0.1) / 0.05) / (2.0 * k_a) + 2.0 * span
        max_steps = int(np.clip(3.0 * horizon / dt, BASIN_MAX_STEPS, 20_000))
    result = navigation_flow(scene, k_a, starts, dt=dt, max_steps=max_steps, field=field)
    outcome, finals = result.outcome.copy(), result.final.copy()
    stalled = np.flatnonzero(outcome == FlowOutcome.STALLED)
    if stalled.size:
        again = navigation_flow(
            scene, k_a, finals[stalled], dt=dt, max_steps=max_steps, patience=RETRY_PATIENCE, field=field
        )
        outcome[stalled], finals[stalled] = again.outcome, again.final
    trapped = int(np.sum(outcome != FlowOutcome.CONVERGED))
    return BasinEstimate(starts=starts, outcome=outcome, finals=finals, ci=clopper_pearson(trapped, int(samples)))
