"""formation_v0 against PettingZoo's conformance tests, plus determinism, spaces and pickling."""

from __future__ import annotations

import functools
import os
import pickle
import warnings
from typing import Any

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test, seed_test

from rantzer_envs import formation_v0
from rantzer_envs.scenes.formations import FORMATION_PRESETS

#: Every preset; the scalable ones at small N.
PRESET_KWARGS = [
    {"formation": name, **({"num_robots": 7} if name in ("line", "grid", "random") else {})}
    for name in FORMATION_PRESETS
]


def _ids(kwargs: dict[str, Any]) -> str:
    return str(kwargs["formation"])


@pytest.mark.parametrize("kwargs", PRESET_KWARGS, ids=_ids)
def test_parallel_api(kwargs: dict[str, Any]) -> None:
    parallel_api_test(formation_v0.parallel_env(**kwargs), num_cycles=200)


@pytest.mark.parametrize("kwargs", PRESET_KWARGS, ids=_ids)
def test_aec_api(kwargs: dict[str, Any]) -> None:
    with warnings.catch_warnings():
        # the formation errors are unbounded (documented); api_test warns about infinite bounds
        warnings.filterwarnings("ignore", message="Agent's (minimum|maximum) observation space value")
        api_test(formation_v0.env(**kwargs), num_cycles=100)


@pytest.mark.parametrize("reward", ["agent", "team"])
def test_parallel_api_team_reward(reward: str) -> None:
    parallel_api_test(formation_v0.parallel_env(formation="random", num_robots=5, reward=reward), num_cycles=100)


def test_pettingzoo_seed_max_cycles_and_render_tests() -> None:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    parallel_seed_test(functools.partial(formation_v0.parallel_env, formation="random", num_robots=6))
    seed_test(functools.partial(formation_v0.env, formation="square"), num_cycles=50)
    max_cycles_test(formation_v0)
    render_test(functools.partial(formation_v0.env, formation="hexagon"))


def test_metadata_and_module_entry_points() -> None:
    md = formation_v0.metadata
    assert md["name"] == "formation_v0"
    assert set(md["render_modes"]) == {"human", "rgb_array"}
    assert md["render_fps"] > 0 and md["is_parallelizable"] is True
    assert isinstance(formation_v0.raw_env(formation="square"), formation_v0.FormationEnv)
    aec = formation_v0.env(formation="square")
    assert aec.metadata["name"] == "formation_v0"


def _rollout(env: Any, seed: int, steps: int) -> list[Any]:
    """Observations, rewards, terminations and infos of ``steps`` steps with seeded random actions."""
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace: list[Any] = [{a: o.copy() for a, o in obs.items()}]
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            trace.append({a: o.copy() for a, o in obs.items()})
        acts = {a: rng.uniform(-1.2, 1.2, 2).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        trace.append(({a: o.copy() for a, o in obs.items()}, rew, term, trunc, infos))
    return trace


def _assert_same(a: Any, b: Any) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b


@pytest.mark.parametrize(("formation", "num_robots"), [("square", None), ("random", 10), ("random", 40)])
def test_seeded_rollouts_are_identical(formation: str, num_robots: int | None) -> None:
    kwargs = {"formation": formation, "num_robots": num_robots, "max_cycles": 60}
    a = _rollout(formation_v0.parallel_env(**kwargs), 3, 200)
    b = _rollout(formation_v0.parallel_env(**kwargs), 3, 200)
    _assert_same(a, b)
    c = _rollout(formation_v0.parallel_env(**kwargs), 4, 200)
    assert not np.array_equal(a[0]["robot_0"], c[0]["robot_0"])


def test_spaces_are_built_once_and_observations_stay_inside() -> None:
    env = formation_v0.parallel_env(formation="random", num_robots=12, max_cycles=300)
    agent = env.possible_agents[0]
    assert env.observation_space(agent) is env.observation_space(agent)
    assert env.action_space(agent) is env.action_space(agent)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    checked = 0
    for t in range(600):
        if not env.agents:
            obs, _ = env.reset()
        for a, o in obs.items():
            assert o.dtype == np.float32
            assert env.observation_space(a).contains(o), (t, a)
            checked += 1
        state = env.state()
        assert env.state_space.contains(state)
        extreme = rng.choice([-1e3, -1.0, 0.0, 1.0, 1e3], size=(len(env.agents), 2))
        acts = {a: extreme[k].astype(np.float32) for k, a in enumerate(env.agents)}
        obs, *_ = env.step(acts)
    assert checked > 5000


def test_sensed_slots_are_used_and_bounded() -> None:
    env = formation_v0.parallel_env(formation="paper-fig2-wide")
    spec = env.config.spec
    obs, _ = env.reset(seed=0, options={"start": 0.5 * spec.desired})
    layout = env.layout
    seen = 0
    for _ in range(50):
        for o in obs.values():
            local = layout.decode(o)
            seen += int(local.sensed_valid.sum())
            assert np.all(np.linalg.norm(local.sensed, axis=1) <= spec.sensing_range * (1 + 1e-5))
        if not env.agents:
            break
        obs, *_ = env.step({a: np.array([0.3, -0.2], np.float32) for a in env.agents})
    assert seen > 0


def test_pickled_env_continues_identically() -> None:
    env = formation_v0.parallel_env(formation="grid", num_robots=9, max_cycles=1000)
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(10):
        env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))
    acts = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents} for _ in range(20)]
    for act in acts:
        o1, r1, *_ = env.step(act)
        o2, r2, *_ = clone.step(act)
        _assert_same(o1, o2)
        assert r1 == r2
    # the seeded generator is carried along
    assert env.np_random.integers(1 << 30) == clone.np_random.integers(1 << 30)
