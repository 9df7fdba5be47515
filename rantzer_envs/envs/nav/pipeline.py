"""The rules of one RantzerNav step, written once for the single env (Python floats) and the batched env (arrays).

    action -> clip to the Box -> saturate to the unit disc -> displacement (kinematics)
           -> collide (backend: pymunk sweep | exact numpy circle sweep) -> back off from the contact
           -> sense and encode (:mod:`~rantzer_envs.world.sensing`, the layout) -> reward terms -> outcome

Every function here is plain arithmetic that works on Python floats and on numpy arrays alike; where a
function needs ``sqrt``/``minimum``/``maximum`` it takes the namespace ``xp``
(:data:`~rantzer_envs.world.scalar.SCALAR` for floats, ``numpy`` for arrays), so the single env pays no numpy
call overhead and the batched env no Python loop. A new reward term, kinematics model or contact rule is one
edit here.
"""

from __future__ import annotations

from typing import Any

from rantzer_envs.envs.nav.config import RewardWeights
from rantzer_envs.world.pymunk_world import CONTACT_SKIN

#: Names of the reward terms, in the order they are summed.
REWARD_TERMS = ("progress", "time", "goal", "collision")


def saturate(ax: Any, ay: Any, xp: Any) -> tuple[Any, Any]:
    """Clip each action component to ``[-1, 1]`` (the action Box, as Gymnasium envs do), then scale the
    vector into the unit disc keeping its direction (dividing by 1 inside the disc is exact)."""
    ax = xp.minimum(1.0, xp.maximum(-1.0, ax))
    ay = xp.minimum(1.0, xp.maximum(-1.0, ay))
    n2 = ax * ax + ay * ay
    n = xp.sqrt(xp.maximum(n2, 1.0))
    return ax / n, ay / n


def displacement(ax: Any, ay: Any, step_len: float) -> tuple[Any, Any]:
    """Kinematics ``q' = v_max a`` held for ``dt`` (zero-order hold): ``delta = (v_max dt) a``."""
    return step_len * ax, step_len * ay


def back_off(alpha: Any, dx: Any, dy: Any, xp: Any) -> Any:
    """The fraction of a motion ``(dx, dy)`` that stops :data:`CONTACT_SKIN` before its first contact at
    ``alpha < 1`` (never negative). Only called for motions that collide (their length is > 0)."""
    return xp.maximum(0.0, alpha - CONTACT_SKIN / xp.sqrt(dx * dx + dy * dy))


def outcome(dist: Any, goal_tolerance: float, collided: Any) -> tuple[Any, Any]:
    """``(success, terminated)``: the goal is reached without a collision; an episode ends on either.

    Works on bools and bool arrays (``x ^ True`` is the negation of both).
    """
    success = (dist <= goal_tolerance) & (collided ^ True)
    return success, success | collided


def reward_terms(w: RewardWeights, prev: Any, now: Any, success: Any, collided: Any) -> dict[str, Any]:
    """The named reward terms: ``progress = w_p (d_prev - d)``, ``time = -w_t``, ``goal = w_g`` on success,
    ``collision = -w_c`` on collision (``0.0 - w * flag`` keeps a zero term ``+0.0``)."""
    return {
        "progress": w.progress * (prev - now),
        "time": -w.time,
        "goal": w.goal * success,
        "collision": 0.0 - w.collision * collided,
    }


def total_reward(terms: dict[str, Any]) -> Any:
    """The reward: the sum of the terms in :data:`REWARD_TERMS` order."""
    return terms["progress"] + terms["time"] + terms["goal"] + terms["collision"]
