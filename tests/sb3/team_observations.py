"""Observations of formation_v1 teams for the team-policy tests (tests/sb3/test_team_*.py)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rantzer_envs import formation_v1
from rantzer_envs.sb3.team_policy import layout_of


def team_observations(n: int, layout: Mapping[str, Any], **kw: object) -> np.ndarray:
    """``(2 n, D)``: the observations of two random teams of ``n`` robots after three random steps (seed 3)."""
    env = formation_v1.batched_env(2, autoreset=False, shape="random", num_robots=n, **layout, **kw)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs, *_ = env.step(rng.uniform(-1, 1, (2, n, 2)))
    return obs.reshape(2 * n, -1)


def shuffle_rows(obs: np.ndarray, layout: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
    """A copy of ``obs`` with, per observation, the neighbour slots (errors with their flags), the sensed robots and
    the sensed obstacles (rows with their flags) permuted."""
    lay = layout_of(layout)
    out = obs.copy()
    for r in range(obs.shape[0]):
        v = lay.views(out[r : r + 1])
        p = rng.permutation(lay.max_degree)
        v["errors"][0] = v["errors"][0][p]
        v["neighbour_valid"][0] = v["neighbour_valid"][0][p]
        v["robots"][0] = v["robots"][0][rng.permutation(lay.max_sensed)]
        v["obstacles"][0] = v["obstacles"][0][rng.permutation(lay.max_obstacles)]
    assert lay.slices["errors"].stop <= obs.shape[1]
    return out
