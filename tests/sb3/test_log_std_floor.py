"""``log_std_floor`` (``LogStdFloor``): PPO's ``log_std`` parameter never goes below the floor while training."""

from __future__ import annotations

import math

import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from rantzer_envs.sb3.log_std_floor import LogStdFloor
from rantzer_envs.sb3.make import make_vec_env

FLOOR = -0.7


class _Watch(BaseCallback):
    """Records the smallest ``log_std`` entry at every env step and after every optimizer step."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[float] = []

    def _on_training_start(self) -> None:
        # registered after LogStdFloor's hook (CallbackList starts its callbacks in order): sees the clamped value
        self.model.policy.optimizer.register_step_post_hook(lambda *_: self._record())

    def _record(self) -> None:
        self.seen.append(float(self.model.policy.log_std.detach().min()))

    def _on_step(self) -> bool:
        self._record()
        return True


def _train(floor: float | None) -> tuple[PPO, _Watch]:
    # a negative entropy coefficient and a large step drive log_std down fast: the floor has work to do
    venv = make_vec_env("RantzerNav-v1", n_envs=2, seed=0)
    model = PPO(
        "MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=4, learning_rate=0.05, ent_coef=-1.0, seed=0,
        device="cpu", policy_kwargs={"net_arch": [8, 8], "log_std_init": 0.0},
    )  # fmt: skip
    watch = _Watch()
    callbacks: list[BaseCallback] = [] if floor is None else [LogStdFloor(floor)]
    model.learn(total_timesteps=256, callback=CallbackList([*callbacks, watch]))
    venv.close()
    return model, watch


def test_log_std_never_goes_below_the_floor() -> None:
    _, free = _train(None)
    assert min(free.seen) < FLOOR - 0.5  # without the floor this run drives log_std well below it
    model, watch = _train(FLOOR)
    assert len(watch.seen) > 128 + 4  # every env step and every gradient step was seen
    assert min(watch.seen) >= FLOOR
    assert float(model.policy.log_std.detach().min()) == pytest.approx(FLOOR)  # it sat on the floor
    assert math.isclose(min(watch.seen), FLOOR, rel_tol=0, abs_tol=1e-6)


def test_floor_needs_a_log_std_parameter_and_a_finite_value() -> None:
    with pytest.raises(ValueError, match="log_std_floor=nan: must be a finite number"):
        LogStdFloor(float("nan"))
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=16, batch_size=16, device="cpu")  # categorical: no log_std
    with pytest.raises(ValueError, match="has no log_std parameter"):
        model.learn(total_timesteps=16, callback=LogStdFloor(-1.0))
