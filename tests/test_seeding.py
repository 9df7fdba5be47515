"""The evaluation seed stream: any evaluation seed works, and no evaluation reset seed is a training one."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rantzer_envs.bench import BenchConfig
from rantzer_envs.bench.plan import build_plan
from rantzer_envs.seeding import EVAL_SEED_BASE, check_training_seed, evaluation_seed, evaluation_seeds

COPIES = st.integers(min_value=1, max_value=64)


@given(seed=st.integers(min_value=0, max_value=10**12), episode=st.integers(min_value=0, max_value=10**6))
def test_every_evaluation_seed_is_in_the_evaluation_stream(seed: int, episode: int) -> None:
    assert evaluation_seed(seed, episode) == EVAL_SEED_BASE + seed + episode >= EVAL_SEED_BASE


@given(seed=st.integers(min_value=-(10**7), max_value=10**7), copies=COPIES)
def test_training_seeds_never_reach_the_evaluation_stream(seed: int, copies: int) -> None:
    try:
        accepted = check_training_seed(seed, copies)
    except ValueError as exc:
        assert f"seed={seed}" in str(exc)
        assert seed < 0 or seed + copies > EVAL_SEED_BASE  # refused only when a reset seed would leave the range
        return
    resets = range(accepted, accepted + copies)  # what make_vec_env seeds its copies with
    assert min(resets) >= 0 and max(resets) < EVAL_SEED_BASE <= evaluation_seed(0)


def test_bad_seeds_are_named() -> None:
    for bad in (-1, True, 1.5):
        with pytest.raises(ValueError, match="seed="):
            evaluation_seed(bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="count=0"):
        evaluation_seeds(0, 0)
    assert evaluation_seeds(11, 3) == [EVAL_SEED_BASE + 11, EVAL_SEED_BASE + 12, EVAL_SEED_BASE + 13]


@pytest.mark.parametrize("seed", [0, 11, 999_999, 5 * 10**9])
def test_bench_takes_any_seed_and_resets_on_the_evaluation_stream(seed: int) -> None:
    plan = build_plan(BenchConfig(suites=["paper", "random"], episodes=3, seed=seed, policies=["zero"]))
    seeds = [e.seed for episodes in plan.suites.values() for e in episodes]
    assert min(seeds) == EVAL_SEED_BASE + seed
    with pytest.raises(ValueError):
        check_training_seed(min(seeds))  # an evaluation reset seed is never a valid training seed
