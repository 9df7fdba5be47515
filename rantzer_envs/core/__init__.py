"""The math core: one copy of each equation of docs/theory.md, numpy only."""

from rantzer_envs.core.bounds import gain_bound_formation, gain_bound_single, m1, m2
from rantzer_envs.core.flow import FlowOutcome, FlowResult, integrate_flow
from rantzer_envs.core.profile import RepulsiveProfile

__all__ = [
    "FlowOutcome",
    "FlowResult",
    "RepulsiveProfile",
    "gain_bound_formation",
    "gain_bound_single",
    "integrate_flow",
    "m1",
    "m2",
]
