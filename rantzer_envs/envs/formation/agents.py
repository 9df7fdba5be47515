"""The PettingZoo side of a formation step, shared by ``formation_v0`` and ``formation_v1``: each agent's info
and the per-agent dictionaries that end a ``step``."""

from __future__ import annotations

from typing import Any


def agent_info(reward_terms: dict[str, float], success: bool, collision: bool, collided: bool) -> dict[str, Any]:
    """An agent's step info: its reward terms, the team's ``is_success`` and ``collision`` (any robot), and
    ``agent_collided`` (this robot)."""
    return {"reward_terms": reward_terms, "is_success": success, "collision": collision, "agent_collided": collided}


def end_step(env: Any, obs: Any, done: bool, truncated: bool) -> tuple[dict[str, Any], ...]:
    """The ``observations``, ``terminations`` and ``truncations`` of ``env``'s live agents (one row of ``obs`` per
    agent); an episode that ends removes every agent, and a ``human`` env draws the frame."""
    agents = env.agents
    observations = dict(zip(agents, obs))
    terminations = dict.fromkeys(agents, done)
    truncations = dict.fromkeys(agents, truncated)
    if done or truncated:
        env.agents = []
        env._live = frozenset()
    if env.render_mode == "human":
        env.render()
    return observations, terminations, truncations
