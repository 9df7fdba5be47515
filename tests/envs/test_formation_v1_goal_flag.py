"""formation_v1 ``goal_flag``: the shape and goal tasks share one observation size (goal columns and a flag)."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs import formation_v1

COMMON = {"shape": "random", "num_robots": 5, "max_degree": 8, "max_sensed": 8}


def _obs(kernels: str, **kw: object) -> tuple[np.ndarray, object]:
    env = formation_v1.batched_env(3, kernels=kernels, autoreset=False, **{**COMMON, **kw})
    obs, _ = env.reset(seed=7)
    obs, *_ = env.step(np.full((3, 5, 2), 0.3))
    return obs, env


@pytest.mark.parametrize("kernels", ["numpy", "numba"])
def test_goal_flag_gives_one_size_and_the_flag(kernels: str) -> None:
    shape_obs, shape_env = _obs(kernels, goal_flag=True)
    goal_obs, goal_env = _obs(kernels, goal_flag=True, task="goal", obstacles=6)
    assert shape_obs.shape[-1] == goal_obs.shape[-1] == shape_env.layout.size
    s = shape_env.layout.slices
    assert np.all(shape_obs[..., s["goal"]] == 0.0)
    assert np.all(shape_obs[..., s["goal_flag"]] == 0.0)
    assert np.all(goal_obs[..., s["goal_flag"]] == 1.0)
    assert np.abs(goal_obs[..., s["goal"]]).max() > 0.1
    # every other column is the plain layout's (goal task: the goal columns too)
    plain, plain_env = _obs(kernels, task="goal", obstacles=6)
    p = plain_env.layout.slices
    assert p["goal"] == s["goal"] and s["goal_flag"].start == plain_env.layout.size
    np.testing.assert_array_equal(goal_obs[..., : plain_env.layout.size], plain)
    decoded = shape_env.layout.decode(shape_obs)
    assert not decoded["goal_flag"].any() and goal_env.layout.decode(goal_obs)["goal_flag"].all()
    low, high = shape_env.single_observation_space.low, shape_env.single_observation_space.high
    assert low[s["goal_flag"]][0] == 0.0 and high[s["goal_flag"]][0] == 1.0


def test_goal_flag_numpy_and_numba_agree() -> None:
    a, _ = _obs("numpy", goal_flag=True, task="goal", obstacles=6)
    b, _ = _obs("numba", goal_flag=True, task="goal", obstacles=6)
    np.testing.assert_array_equal(a, b)


def test_goal_flag_must_be_bool() -> None:
    with pytest.raises(ValueError, match="goal_flag=1: must be True or False"):
        formation_v1.parallel_env(goal_flag=1)
