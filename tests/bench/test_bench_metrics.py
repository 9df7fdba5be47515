"""Wilson intervals, McNemar's exact test and the per-suite summaries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rantzer_envs.bench.metrics import EpisodeResult, mcnemar, paired_comparisons, summarize, wilson_interval


def _wilson_closed_form(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (47, 200), (1, 1)])
def test_wilson_matches_closed_form(k: int, n: int) -> None:
    assert wilson_interval(k, n) == pytest.approx(_wilson_closed_form(k, n), abs=1e-12)


def test_wilson_empty() -> None:
    lo, hi = wilson_interval(0, 0)
    assert math.isnan(lo) and math.isnan(hi)


def test_mcnemar_exact_p_value() -> None:
    # 8 discordant pairs, all favouring A: two-sided exact p = 2 * 0.5**8
    a = [True] * 10 + [False] * 2
    b = [True] * 2 + [False] * 10
    both, a_only, b_only, neither, p = mcnemar(a, b)
    assert (both, a_only, b_only, neither) == (2, 8, 0, 2)
    assert p == pytest.approx(2 * 0.5**8)
    assert mcnemar([True, False], [True, False])[4] == 1.0  # no discordant pair
    with pytest.raises(ValueError, match="lengths"):
        mcnemar([True], [True, False])


def _result(policy: str, episode: int, outcome: str, **kw: float) -> EpisodeResult:
    base = dict(
        steps=10,
        time_to_goal=1.0 if outcome == "success" else math.nan,
        path_length=4.0,
        straight_line=2.0,
        min_clearance=0.3,
        control_effort=1.5,
        final_distance=0.0,
    )
    base.update(kw)
    seed = 1_000_000 + episode
    return EpisodeResult(policy, "random", "random", episode, seed, outcome, **base)  # type: ignore[arg-type]


def test_summarize_rates_and_metrics() -> None:
    outcomes = ["success", "success", "collision", "stalled", "timeout", "success"]
    rows = [_result("p", k, o, min_clearance=0.1 * k) for k, o in enumerate(outcomes)]
    s = summarize(rows)
    assert s["episodes"] == 6
    assert s["success_rate"]["value"] == pytest.approx(0.5) and s["success_rate"]["count"] == 3
    assert s["success_rate"]["ci"] == pytest.approx(list(wilson_interval(3, 6)))
    assert s["stalled_rate"]["value"] == pytest.approx(1 / 6)
    assert sum(s[f"{o}_rate"]["count"] for o in ("success", "collision", "stalled", "timeout")) == 6
    assert s["time_to_goal"]["n"] == 3 and s["path_ratio"]["median"] == pytest.approx(2.0)
    assert s["min_clearance"]["min"] == pytest.approx(0.0)


def test_paired_comparisons_pair_by_episode() -> None:
    a = [_result("A", k, "success") for k in range(6)]
    b = [_result("B", k, "success" if k < 1 else "stalled") for k in range(6)]
    (c,) = paired_comparisons(a + b[::-1])
    assert (c.policy_a, c.policy_b, c.n, c.a_only, c.b_only, c.both) == ("A", "B", 6, 5, 0, 1)
    assert c.p_value == pytest.approx(2 * 0.5**5)
    assert np.isfinite(c.as_dict()["p_value"])
