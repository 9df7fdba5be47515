"""``--sweep-gain LO:HI:N``: success of the analytic controller against ``k_a / (M m1)``, per scene."""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import Any

import numpy as np

from rantzer_envs.bench.episodes import Episode
from rantzer_envs.bench.metrics import EpisodeResult, wilson_interval
from rantzer_envs.bench.safe_gains import paper_bound
from rantzer_envs.bench.specs import PolicySpec
from rantzer_envs.scenes.model import NavScene


def sweep_label(factor: float) -> str:
    """The policy label of one sweep point (the ``analytic:paper=F`` spec)."""
    return f"analytic:paper={factor:.6g}"


def sweep_policies(factors: Sequence[float]) -> tuple[PolicySpec, ...]:
    """``analytic:paper=F`` for every factor: ``k_a = F x M m1`` on every scene."""
    return tuple(PolicySpec(text=sweep_label(f), kind="analytic", gain="paper", factor=f) for f in factors)


def _safe_ratio(episode: Episode) -> float | None:
    scene = episode.scene
    if not isinstance(scene, NavScene) or episode.safe_gain is None:
        return None
    bound = paper_bound(scene)
    return episode.safe_gain / bound if bound > 0 else None


def _curve(
    label: str,
    factors: Sequence[float],
    rows: list[list[EpisodeResult]],
    safe: float | None,
) -> dict[str, Any]:
    rates, cis = [], []
    for per_factor in rows:
        k = sum(r.outcome == "success" for r in per_factor)
        n = len(per_factor)
        rates.append(k / n if n else None)
        cis.append(list(wilson_interval(k, n)))
    return {
        "label": label,
        "episodes": len(rows[0]) if rows else 0,
        "success_rate": rates,
        "ci": cis,
        "safe_ratio": safe,
    }


def sweep_block(
    factors: Sequence[float],
    results: Sequence[EpisodeResult],
    suites: dict[str, tuple[Episode, ...]],
    sampled: Collection[str] = ("random",),
) -> dict[str, Any]:
    """The ``sweep`` entry of ``results.json``: one curve per named scene, one per ``sampled`` suite.

    Each curve has ``success_rate`` and its Wilson ``ci`` per factor, and ``safe_ratio``: the
    auditor's safe gain over ``M m1`` (the median over the episodes for a random suite).
    """
    by_key: dict[tuple[str, str, int], EpisodeResult] = {(r.policy, r.suite, r.episode): r for r in results}
    curves = []
    for name, episodes in suites.items():
        groups: dict[str, list[Episode]] = {}
        for e in episodes:
            groups.setdefault(name if name in sampled else e.scene_name, []).append(e)
        for label, eps in groups.items():
            rows = [[by_key[(sweep_label(f), name, e.episode)] for e in eps] for f in factors]
            ratios = [r for r in (_safe_ratio(e) for e in eps) if r is not None]
            safe = float(np.median(ratios)) if ratios else None
            title = label if name not in sampled else f"{name} ({len(eps)} scenes)"
            curves.append(_curve(title, factors, rows, safe))
    return {"factors": list(factors), "x": "k_a / (M m1)", "paper_bound": 1.0, "curves": curves}
