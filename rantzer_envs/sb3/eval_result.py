"""What an evaluation of an SB3 model needs of it (:class:`Predictor`) and what it reports (:class:`EvalResult`),
shared by the bench-run evaluation (:mod:`~rantzer_envs.sb3.evaluation`) and formation_v1's
(:mod:`~rantzer_envs.sb3.formation_v1_eval`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Protocol


class Predictor(Protocol):
    """What the evaluation needs of a model: SB3's ``predict``."""

    def predict(
        self,
        observation: Any,
        state: Any = ...,
        episode_start: Any = ...,
        deterministic: bool = ...,
    ) -> Any:
        """``(actions, state)`` for a batch of observations."""


@dataclass(frozen=True)
class EvalResult:
    """Outcome rates over ``episodes`` seeded episodes (the bench's outcome classes).

    Attributes
    ----------
    episodes : int
    success_rate, collision_rate, stalled_rate, timeout_rate : float
        Fractions of episodes that ended in each of the bench's outcomes (they add up to 1).
    mean_return : float
        Mean undiscounted episode return over the bench's episode (for a formation: the mean over agents).
    mean_length : float
        Mean episode length in steps.
    seeds : (int, int)
        First and last seed used.
    wall_time_s : float
    outcomes : tuple of str
        The outcome of every episode, in seed order.
    """

    episodes: int
    success_rate: float
    collision_rate: float
    stalled_rate: float
    timeout_rate: float
    mean_return: float
    mean_length: float
    seeds: tuple[int, int]
    wall_time_s: float
    outcomes: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        out = asdict(self)
        out["seeds"] = list(self.seeds)
        out["outcomes"] = list(self.outcomes)
        return out
