"""Shared test fixtures (keep small).

Registers the ``rantzer`` hypothesis profile (deterministic, no deadline, modest example counts) and
loads it; gives the paper-fig1 repulsive profile as a fixture.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, settings

from rantzer_envs.core.profile import RepulsiveProfile

settings.register_profile(
    "rantzer",
    max_examples=30,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("rantzer")


@pytest.fixture
def fig1_profile() -> RepulsiveProfile:
    """The repulsion of the paper's Figure 1 (docs/theory.md, "Figure 1 of the paper"): ``k_r = 0.0024665, c = 0.3,
    d = 1``."""
    return RepulsiveProfile(k_r=0.0024665, c=0.3, d=1.0)
