"""``LogStdFloor``: keep a Gaussian policy's ``log_std`` parameter at or above a floor while training.

PPO learns a state-independent ``log_std``; on dense scenes it keeps shrinking it until exploration stops and
training collapses. The hyperparameter ``log_std_floor`` (``rantzer_envs.sb3.hyperparams``) adds this callback:
the parameter is clamped to ``>= floor`` when training starts and after every optimizer step (a post-step hook
on the policy's optimizer), so neither a rollout nor a gradient step ever sees ``log_std < floor``. Unlike
``GoalFramePolicy``'s ``log_std_min`` (a clamp inside the action distribution that leaves the parameter free),
the parameter itself stays above the floor, for any SB3 policy that has one (``MlpPolicy`` of PPO or A2C).
"""

from __future__ import annotations

import math
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback


class LogStdFloor(BaseCallback):
    """Clamp ``model.policy.log_std`` (any shape) to ``>= floor`` at training start and after every optimizer step.

    Parameters
    ----------
    floor : float
        The smallest ``log_std`` allowed (a std of ``exp(floor)``); finite.
    """

    def __init__(self, floor: float, verbose: int = 0) -> None:
        super().__init__(verbose)
        if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not math.isfinite(floor):
            raise ValueError(f"log_std_floor={floor!r}: must be a finite number")
        self.floor = float(floor)
        self._hook: Any = None

    def _log_std(self) -> th.nn.Parameter:
        log_std = getattr(self.model.policy, "log_std", None)
        if not isinstance(log_std, th.nn.Parameter):
            name = type(self.model.policy).__name__
            raise ValueError(
                f"log_std_floor={self.floor}: policy {name} has no log_std parameter (a state-independent Gaussian "
                "of PPO or A2C is needed)"
            )
        return log_std

    def clamp(self) -> None:
        """Raise every entry of ``log_std`` below the floor to the floor (in place, outside autograd)."""
        with th.no_grad():
            self._log_std().clamp_(min=self.floor)

    def _on_training_start(self) -> None:
        self.clamp()
        self._hook = self.model.policy.optimizer.register_step_post_hook(lambda *_: self.clamp())

    def _on_training_end(self) -> None:
        if self._hook is not None:
            self._hook.remove()
            self._hook = None

    def _on_step(self) -> bool:
        return True
