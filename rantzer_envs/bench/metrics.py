"""Summary statistics of benchmark episodes: outcome rates with Wilson intervals and paired McNemar tests."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from scipy.stats import binomtest

OUTCOMES = ("success", "collision", "stalled", "timeout")
CONFIDENCE = 0.95


@dataclass(frozen=True)
class EpisodeResult:
    """One episode of one policy: the columns of ``episodes.csv`` (``docs/bench.md``, "Metrics" and
    "``episodes.csv``"; ``nan`` where undefined), and ``episode_return``, the sum of the env's rewards (formation:
    the agents' mean), which is not a column (it depends on the env's reward weights)."""

    policy: str
    suite: str
    scene: str
    episode: int
    seed: int
    outcome: str
    steps: int
    time_to_goal: float
    path_length: float
    straight_line: float
    min_clearance: float
    control_effort: float
    final_distance: float
    episode_return: float = math.nan

    @property
    def path_ratio(self) -> float:
        """Path length over straight-line distance (``nan`` when undefined)."""
        if not math.isfinite(self.straight_line) or self.straight_line <= 0:
            return math.nan
        return self.path_length / self.straight_line

    def row(self) -> dict[str, Any]:
        """The ``episodes.csv`` row (field order of the dataclass, then ``path_ratio``)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["path_ratio"] = self.path_ratio
        return out


def wilson_interval(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion; ``(nan, nan)`` when ``trials == 0``."""
    if trials == 0:
        return (math.nan, math.nan)
    ci = binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def rate(outcomes: Sequence[str], which: str) -> dict[str, Any]:
    """``{"value", "ci": [lo, hi], "count", "n"}`` for the outcome ``which``."""
    n = len(outcomes)
    k = sum(1 for o in outcomes if o == which)
    lo, hi = wilson_interval(k, n)
    return {"value": k / n if n else math.nan, "ci": [lo, hi], "count": k, "n": n}


def describe(values: Sequence[float]) -> dict[str, Any]:
    """``{"mean", "median", "min", "max", "n"}`` over the finite values (``nan`` when none)."""
    arr = np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)
    if arr.size == 0:
        return {"mean": math.nan, "median": math.nan, "min": math.nan, "max": math.nan, "n": 0}
    return {
        "mean": float(arr.mean()),
        "median": float(np.median(arr)),
        "min": float(arr.min()),
        "max": float(arr.max()),
        "n": int(arr.size),
    }


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Rates and metric summaries of one policy on one suite (the ``results.json`` entry)."""
    outcomes = [r.outcome for r in results]
    out: dict[str, Any] = {"episodes": len(results)}
    for name in OUTCOMES:
        out[f"{name}_rate"] = rate(outcomes, name)
    out["time_to_goal"] = describe([r.time_to_goal for r in results if r.outcome == "success"])
    out["path_ratio"] = describe([r.path_ratio for r in results])
    out["min_clearance"] = describe([r.min_clearance for r in results])
    out["control_effort"] = describe([r.control_effort for r in results])
    return out


@dataclass(frozen=True)
class PairedComparison:
    """Exact McNemar test of success between two policies on the same episodes: ``a_only`` (A succeeded, B
    not), ``b_only`` the reverse; ``p_value`` is the two-sided binomial test of ``a_only`` out of the discordant
    pairs against 1/2 (1.0 without any)."""

    suite: str
    policy_a: str
    policy_b: str
    n: int
    both: int
    a_only: int
    b_only: int
    neither: int
    p_value: float

    def as_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["test"] = "exact McNemar (two-sided binomial test on discordant pairs)"
        return out


def mcnemar(success_a: Sequence[bool], success_b: Sequence[bool]) -> tuple[int, int, int, int, float]:
    """``(both, a_only, b_only, neither, p_value)`` of paired success flags of equal length."""
    if len(success_a) != len(success_b):
        n_a, n_b = len(success_a), len(success_b)
        raise ValueError(f"success flags: lengths {n_a} and {n_b} differ; pairs must match")
    a = np.asarray(success_a, dtype=bool)
    b = np.asarray(success_b, dtype=bool)
    both, a_only = int(np.sum(a & b)), int(np.sum(a & ~b))
    b_only, neither = int(np.sum(~a & b)), int(np.sum(~a & ~b))
    discordant = a_only + b_only
    p = 1.0 if discordant == 0 else float(binomtest(a_only, discordant, 0.5).pvalue)
    return both, a_only, b_only, neither, p


def paired_comparisons(results: Sequence[EpisodeResult]) -> list[PairedComparison]:
    """McNemar tests between every pair of policies, per suite, on the episodes both ran."""
    out: list[PairedComparison] = []
    suites = sorted({r.suite for r in results}, key=[r.suite for r in results].index)
    for suite in suites:
        by_policy: dict[str, dict[int, bool]] = {}
        for r in results:
            if r.suite == suite:
                by_policy.setdefault(r.policy, {})[r.episode] = r.outcome == "success"
        names = list(by_policy)
        for i, pa in enumerate(names):
            for pb in names[i + 1 :]:
                common = sorted(set(by_policy[pa]) & set(by_policy[pb]))
                sa = [by_policy[pa][e] for e in common]
                sb = [by_policy[pb][e] for e in common]
                both, a_only, b_only, neither, p = mcnemar(sa, sb)
                out.append(PairedComparison(suite, pa, pb, len(common), both, a_only, b_only, neither, p))
    return out
