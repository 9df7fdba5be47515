"""The compiled formation_v1 step (kernels="numba") equals the numpy engine bit for bit, contacts and resets
included; where it does not apply (lidar, large scenes, large teams) the numpy path runs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rantzer_envs import formation_v1
from rantzer_envs.envs.formation.v1.compiled import compiled_kernels, resolve_kernels

FIELD = {"num_obstacles": 12, "half_size": 3.0, "min_start_goal": 2.0}
CASES = [
    {"formation": "square", "obstacles": FIELD, "max_cycles": 40, "dt": 0.05},
    {"formation": "random", "num_robots": 6, "shape": "random", "task": "goal", "obstacles": FIELD, "max_cycles": 30,
     "dt": 0.05},
    {"formation": "hexagon", "obstacles": FIELD, "max_cycles": 35, "reward": "team", "dt": 0.05},
    {"formation": "grid", "num_robots": 16, "obstacles": {"num_obstacles": 30, "half_size": 4.0}, "max_cycles": 25,
     "dt": 0.05},
    {"formation": "square", "obstacles": {"num_obstacles": 10, "half_size": 2.5}, "terminate_on_collision": True,
     "dt": 0.05},
    {"formation": "triangle", "max_cycles": 30, "dt": 0.05},  # no obstacles: walls and robots only
]  # fmt: skip


def crowding(positions: np.ndarray, rng: np.random.Generator, push: float = 1.5) -> np.ndarray:
    """Actions ``(B, N, 2)`` driving each copy's robots towards their centroid, plus noise (some out of range)."""
    towards = positions.mean(axis=-2, keepdims=True) - positions
    towards /= np.maximum(np.linalg.norm(towards, axis=-1, keepdims=True), 1e-9)
    return push * towards + rng.uniform(-1.0, 1.0, positions.shape)


def pair(num_envs: int, **kwargs: Any) -> tuple[Any, Any]:
    numpy_env = formation_v1.batched_env(num_envs, kernels="numpy", **kwargs)
    numba_env = formation_v1.batched_env(num_envs, kernels="numba", **kwargs)
    assert numpy_env.kernels == "numpy" and numba_env.kernels == "numba"
    return numpy_env, numba_env


def assert_same_step(a: tuple[Any, ...], b: tuple[Any, ...]) -> None:
    for x, y in zip(a[:4], b[:4]):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    for key in ("is_success", "collision", "reset"):
        assert np.array_equal(a[4][key], b[4][key]), key
    for name, term in a[4]["reward_terms"].items():
        assert np.array_equal(term, b[4]["reward_terms"][name]), name


@pytest.mark.parametrize("kwargs", CASES, ids=lambda k: "-".join(f"{a}={b}" for a, b in k.items() if a != "obstacles"))
def test_compiled_rollout_equals_numpy_bit_for_bit(kwargs: dict[str, Any]) -> None:
    ref, fast = pair(6, **kwargs)
    assert fast._compiled_step_applies() and not ref._compiled_step_applies()
    obs_a, _ = ref.reset(seed=3)
    obs_b, _ = fast.reset(seed=3)
    assert np.array_equal(obs_a, obs_b)
    rng = np.random.default_rng(0)
    contacts = resets = 0
    for _ in range(100):
        actions = crowding(ref.positions, rng)
        out_a, out_b = ref.step(actions), fast.step(actions)
        assert_same_step(out_a, out_b)
        assert np.array_equal(ref.positions, fast.positions)
        assert np.array_equal(ref.state(), fast.state())
        contacts += int(out_a[4]["collision"].sum())
        resets += int(out_a[4]["reset"].sum())
    assert contacts > 50 and resets > 0  # the comparison covered contacts and auto-resets


def test_partial_resets_and_a_reseeded_row_stay_equal() -> None:
    kwargs = {"formation": "square", "task": "goal", "obstacles": 8, "max_cycles": 12}
    ref, fast = pair(5, autoreset=False, **kwargs)
    ref.reset(seed=9)
    fast.reset(seed=9)
    rng = np.random.default_rng(1)
    for t in range(40):
        actions = crowding(ref.positions, rng, push=0.5)
        out_a, out_b = ref.step(actions), fast.step(actions)
        assert_same_step(out_a, out_b)
        ended = out_a[2] | out_a[3]
        if ended.any():
            seed = 100 + t if t % 2 else None
            assert np.array_equal(ref.reset_rows(ended, seed=seed), fast.reset_rows(ended, seed=seed))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), push=st.floats(0.0, 3.0), dt=st.sampled_from([0.02, 0.05, 0.2]))
def test_random_states_and_speeds_stay_equal(seed: int, push: float, dt: float) -> None:
    kwargs = {
        "formation": "square",
        "obstacles": {"num_obstacles": 10, "half_size": 2.2, "min_start_goal": 1.0},
        "max_cycles": 15,
        "dt": dt,
    }
    ref, fast = pair(4, **kwargs)
    assert np.array_equal(ref.reset(seed=seed)[0], fast.reset(seed=seed)[0])
    rng = np.random.default_rng(seed)
    for _ in range(25):
        actions = crowding(ref.positions, rng, push)
        assert_same_step(ref.step(actions), fast.step(actions))
    assert np.array_equal(ref.positions, fast.positions)


def test_a_dropped_active_robot_raises_the_numpy_error() -> None:
    start = np.array([[0.0, 0.0], [0.25, 0.0], [0.0, 0.25], [-0.25, 0.0]])
    errors = []
    for kernels in ("numpy", "numba"):
        env = formation_v1.batched_env(1, kernels=kernels, formation="square", max_sensed=1)
        with pytest.raises(ValueError, match="max_sensed=1") as err:
            env.reset(seed=0, options={"start": start})
        errors.append(str(err.value))
    assert errors[0] == errors[1]


def test_where_the_compiled_step_does_not_apply_the_numpy_path_runs() -> None:
    lidar = formation_v1.batched_env(2, kernels="numba", formation="square", obstacles=4, observation="lidar")
    large = formation_v1.batched_env(1, kernels="numba", formation="grid", num_robots=30, obstacles=4)
    for env in (lidar, large):
        assert env.kernels == "numba" and not env._compiled_step_applies()
        ref = formation_v1.batched_env(env.num_envs, kernels="numpy", **_kwargs_of(env))
        assert np.array_equal(env.reset(seed=1)[0], ref.reset(seed=1)[0])
        actions = crowding(env.positions, np.random.default_rng(2))
        assert_same_step(env.step(actions), ref.step(actions))


def _kwargs_of(env: Any) -> dict[str, Any]:
    cfg = env.config
    if cfg.observation == "lidar":
        return {"formation": "square", "obstacles": 4, "observation": "lidar"}
    return {"formation": "grid", "num_robots": 30, "obstacles": 4}


def test_kernel_choice() -> None:
    assert compiled_kernels() is not None  # the test venv has the fast extra
    assert resolve_kernels("auto") == "numba" and resolve_kernels("numpy") == "numpy"
    assert formation_v1.batched_env(1, formation="square").kernels == "numba"
    assert formation_v1.parallel_env(formation="square").engine.kernels == "numba"
    for bad in ("fast", None, 3):
        with pytest.raises(ValueError, match="kernels="):
            formation_v1.batched_env(1, kernels=bad, formation="square")


def test_an_engine_pickled_on_numba_continues_on_numpy_where_numba_is_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    import pickle

    from rantzer_envs.envs.formation.v1 import fast_step

    kwargs = {"formation": "square", "obstacles": 6, "dt": 0.05}
    fast = formation_v1.batched_env(3, kernels="numba", **kwargs)
    ref = formation_v1.batched_env(3, kernels="numpy", **kwargs)
    fast.reset(seed=4)
    ref.reset(seed=4)
    rng = np.random.default_rng(3)
    for _ in range(10):
        actions = crowding(ref.positions, rng)
        fast.step(actions)
        ref.step(actions)
    blob = pickle.dumps(fast)
    monkeypatch.setattr(fast_step, "compiled_kernels", lambda: None)
    moved = pickle.loads(blob)
    assert moved.kernels == "numpy" and not moved._compiled_step_applies()
    for _ in range(10):
        actions = crowding(ref.positions, rng)
        assert_same_step(moved.step(actions), ref.step(actions))


def test_without_numba_auto_is_numpy_and_numba_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    from rantzer_envs.envs.formation.v1 import compiled, fast_step

    monkeypatch.setattr(compiled, "compiled_kernels", lambda: None)
    monkeypatch.setattr(fast_step, "compiled_kernels", lambda: None)
    env = formation_v1.batched_env(2, formation="square", obstacles=4)
    assert env.kernels == "numpy" and not env._compiled_step_applies()
    with pytest.raises(ValueError, match=r"kernels='numba': numba is not installed.*pip install rantzer_envs\[fast\]"):
        formation_v1.batched_env(2, kernels="numba", formation="square")
