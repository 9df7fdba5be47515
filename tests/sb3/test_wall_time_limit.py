"""``WallTimeLimit`` (``train.py --time-limit``): training stops once the wall-time budget is spent."""

from __future__ import annotations

import time

import gymnasium as gym
import pytest
from stable_baselines3 import PPO

from rantzer_envs.sb3.eval_callback import WallTimeLimit


def _model() -> PPO:
    return PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=64, n_epochs=1, device="cpu", seed=0)


def test_a_spent_budget_stops_at_the_first_step() -> None:
    model = _model()
    model.learn(total_timesteps=10_000, callback=WallTimeLimit(time.perf_counter() - 5.0, 1.0))
    assert model.num_timesteps == 1


def test_an_open_budget_lets_training_finish() -> None:
    model = _model()
    model.learn(total_timesteps=128, callback=WallTimeLimit(time.perf_counter(), 3600.0))
    assert model.num_timesteps == 128


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan")])
def test_bad_limit_names_the_field(bad: float) -> None:
    with pytest.raises(ValueError, match="limit_s="):
        WallTimeLimit(time.perf_counter(), bad)
