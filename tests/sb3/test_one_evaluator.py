"""One evaluator: ``evaluate_episodes`` (train.py's evaluation, the checkpoint figures) and ``rantzer bench`` give the
same outcome, episode by episode, on the same seeds (outcome classes, stall rule and seeds are the bench's)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from rantzer_envs.bench import BenchConfig, run
from rantzer_envs.sb3.evaluation import evaluate_episodes
from rantzer_envs.seeding import evaluation_seeds

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "baselines" / "models" / "ppo-RantzerNav-v0.zip"


class Still:
    """The zero action: stalls wherever it starts."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):  # type: ignore[no-untyped-def]
        return np.zeros((len(observation), 2), dtype=np.float32), None


def _bench(**kwargs: object) -> list[tuple[str, int]]:
    results = run(BenchConfig(suites=["random"], workers=1, plots=False, **kwargs))  # type: ignore[arg-type]
    return [(r.outcome, r.steps) for r in sorted(results.episodes, key=lambda r: r.episode)]


def test_shipped_checkpoint_has_the_same_outcomes_in_both() -> None:
    seeds = evaluation_seeds(0, 30)
    model = PPO.load(SHIPPED, device="cpu")
    ev = evaluate_episodes(model, "RantzerNav-v0", seeds)
    bench = _bench(episodes=30, policies=[f"sb3:PPO:{SHIPPED}"])
    assert len(ev.outcomes) == 30 and [o for o, _ in bench] == list(ev.outcomes)
    assert ev.mean_length == pytest.approx(np.mean([n for _, n in bench]))
    assert ev.success_rate == sum(o == "success" for o, _ in bench) / 30


@pytest.mark.parametrize("env_id", ["RantzerNav-v1", "RantzerNav-v0"])
def test_the_stall_rule_is_the_benchs(env_id: str) -> None:
    ev = evaluate_episodes(Still(), env_id, evaluation_seeds(0, 4))
    bench = _bench(episodes=4, policies=["zero"], env_version=int(env_id[-1]))
    assert ev.outcomes == ("stalled",) * 4 and [o for o, _ in bench] == list(ev.outcomes)
    assert ev.mean_length == np.mean([n for _, n in bench]) == 30  # the 30-step stall window
    assert (ev.stalled_rate, ev.timeout_rate) == (1.0, 0.0)


def test_formation_budget_and_outcomes_match_the_bench() -> None:
    ev = evaluate_episodes(Still(), "formation:square", evaluation_seeds(0, 2), env_kwargs={"max_cycles": 200})
    results = run(
        BenchConfig(
            env="formation",
            env_version=0,
            suites=["random"],
            episodes=2,
            max_steps=200,
            policies=["zero"],
            workers=1,
            plots=False,
        )
    )
    assert [r.outcome for r in results.episodes] == list(ev.outcomes)
    assert ev.mean_length == np.mean([r.steps for r in results.episodes])


def test_bad_env_id() -> None:
    with pytest.raises(ValueError, match="env_id='CartPole-v1'"):
        evaluate_episodes(Still(), "CartPole-v1", [1])
