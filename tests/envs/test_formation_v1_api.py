"""formation_v1 against PettingZoo's conformance tests, plus determinism, spaces, pickling and bad input."""

from __future__ import annotations

import functools
import pickle
import types
import warnings
from typing import Any

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test

from rantzer_envs import formation_v1
from rantzer_envs.scenes.formations import FORMATION_PRESETS

#: Every formation preset (the scalable ones at small N), without and with obstacles.
PRESET_KWARGS = [
    {"formation": name, **({"num_robots": 5} if name in ("line", "grid", "random") else {})}
    for name in FORMATION_PRESETS
]
#: The worlds and modes of the issue: obstacles, lidar, the goal task, random shapes.
WORLD_KWARGS = [
    {"formation": "square", "obstacles": 8},
    {"formation": "hexagon", "obstacles": {"num_obstacles": 12, "half_size": 4.0}, "observation": "lidar"},
    {"formation": "random", "num_robots": 6, "shape": "random", "task": "goal", "obstacles": 20},
    {"formation": "square", "task": "goal", "reward": "team", "obstacles": 8, "observation": "lidar"},
    {"formation": "triangle", "scene": "paper-fig1", "task": "goal"},
    {"formation": "grid", "num_robots": 30, "obstacles": {"num_obstacles": 40, "half_size": 5.0}},
]


def _ids(kwargs: dict[str, Any]) -> str:
    return "-".join(f"{k}={v}" for k, v in kwargs.items() if not isinstance(v, dict))


@pytest.mark.parametrize("kwargs", PRESET_KWARGS + WORLD_KWARGS, ids=_ids)
def test_parallel_api(kwargs: dict[str, Any]) -> None:
    parallel_api_test(formation_v1.parallel_env(**kwargs), num_cycles=150)


@pytest.mark.parametrize("kwargs", PRESET_KWARGS + WORLD_KWARGS, ids=_ids)
def test_aec_api(kwargs: dict[str, Any]) -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Agent's (minimum|maximum) observation space value")
        api_test(formation_v1.env(**kwargs), num_cycles=60)


@pytest.mark.parametrize("kwargs", PRESET_KWARGS + WORLD_KWARGS, ids=_ids)
def test_parallel_seed(kwargs: dict[str, Any]) -> None:
    parallel_seed_test(functools.partial(formation_v1.parallel_env, **kwargs))


@pytest.mark.parametrize("kwargs", [{}, *PRESET_KWARGS, *WORLD_KWARGS], ids=lambda kw: _ids(kw) or "default")
def test_max_cycles(kwargs: dict[str, Any]) -> None:
    """PettingZoo's max_cycles_test builds ``mod.parallel_env(max_cycles=...)`` and ``mod.env(max_cycles=...)``:
    a module-like view of formation_v1 with these arguments bound."""
    mod = types.SimpleNamespace(
        parallel_env=functools.partial(formation_v1.parallel_env, **kwargs),
        env=functools.partial(formation_v1.env, **kwargs),
    )
    max_cycles_test(mod)


def _rollout(env: Any, seed: int, steps: int) -> list[np.ndarray]:
    """Observations, rewards and positions of a seeded random rollout (actions from a seeded generator)."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [np.stack([obs[a] for a in env.possible_agents])]
    for _ in range(steps):
        if not env.agents:
            obs, _ = env.reset()
        acts = {a: rng.uniform(-1.2, 1.2, 2).astype(np.float32) for a in env.agents}
        obs, rew, _, _, _ = env.step(acts)
        out.append(np.stack([obs[a] for a in env.possible_agents]))
        out.append(np.array([rew[a] for a in env.possible_agents]))
        out.append(env.q)
    return out


@pytest.mark.parametrize("kwargs", WORLD_KWARGS[:4], ids=_ids)
def test_seeded_determinism_over_many_steps(kwargs: dict[str, Any]) -> None:
    a = _rollout(formation_v1.parallel_env(**kwargs, max_cycles=120), 7, 400)
    b = _rollout(formation_v1.parallel_env(**kwargs, max_cycles=120), 7, 400)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    c = _rollout(formation_v1.parallel_env(**kwargs, max_cycles=120), 8, 400)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_pickle_mid_episode_continues_identically() -> None:
    env = formation_v1.parallel_env(formation="random", num_robots=6, shape="random", task="goal", obstacles=20)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    acts = [{a: rng.uniform(-1, 1, 2) for a in env.possible_agents} for _ in range(30)]
    for act in acts[:10]:
        env.step(act)
    twin = pickle.loads(pickle.dumps(env))
    for act in acts[10:]:
        o1, r1, *_ = env.step(act)
        o2, r2, *_ = twin.step(act)
        assert all(np.array_equal(o1[a], o2[a]) for a in env.possible_agents) and r1 == r2
    big = formation_v1.batched_env(3, formation="grid", num_robots=30, obstacles={"num_obstacles": 40})
    big.reset(seed=0)
    twin_b = pickle.loads(pickle.dumps(big))
    act = np.random.default_rng(1).uniform(-1, 1, (3, 30, 2))
    assert np.array_equal(big.step(act)[0], twin_b.step(act)[0])


def test_observation_is_independent_of_n_and_m_and_decodes_by_name() -> None:
    sizes = {
        formation_v1.parallel_env(
            formation="random", num_robots=n, shape="random", obstacles=m, max_sensed=4
        ).layout.size
        for n, m in ((4, 0), (9, 8), (30, 40))
    }
    assert len(sizes) == 1
    env = formation_v1.parallel_env(formation="square", task="goal", obstacles=8)
    obs, _ = env.reset(seed=1)
    local = env.layout.decode(obs["robot_0"])
    q = env.q
    slot = env.engine.goals[0] + env.engine.desired[0, 0]
    assert np.allclose(local["goal"], slot - q[0], atol=1e-5)
    assert set(local) >= {"errors", "robots", "obstacles", "walls", "goal"}
    assert env.state().shape == env.state_space.shape


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"formation": "square", "num_robots": 1}, "num_robots"),
        ({"formation": "random", "num_robots": 1}, "num_robots"),
        ({"formation": "square", "max_sensed": 0}, "max_sensed"),
        ({"formation": "square", "max_obstacles": 0}, "max_obstacles"),
        ({"formation": "square", "task": "goal", "goal": (100.0, 0.0)}, "goal"),
        (
            {
                "formation": "square",
                "task": "goal",
                "goal": (0.0, 0.0),
                "scene": {"arena": [[-5, -5], [5, 5]], "obstacles": [{"center": [0.75, 0.0], "radius": 0.3}]},
            },
            "goal",
        ),
        ({"formation": "square", "scenery": 1}, "unknown keyword"),
        ({"formation": "square", "task": "race"}, "task"),
        ({"formation": "square", "obstacles": {"num_obstacles": -1}}, "obstacles.num_obstacles"),
        (
            {
                "formation": "paper-fig2",
                "start": "spec",
                "scene": {
                    "arena": [[-0.05, -0.05], [0.05, 0.05]],
                    "obstacles": [{"center": [0.03, -0.025], "radius": 0.004}],
                },
            },
            "start",
        ),
    ],
)
def test_bad_input_names_the_field(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        formation_v1.parallel_env(**kwargs)


def test_bad_shapes_and_actions() -> None:
    from rantzer_envs.scenes.formations import GENERIC_REPULSION
    from rantzer_envs.scenes.model import FormationSpec

    base = {"num_robots": 3, "robot_radius": 0.1, "sensing_range": 0.4, "repulsion": GENERIC_REPULSION}
    base["arena"] = ((-2, -2), (2, 2))
    with pytest.raises(ValueError, match="disconnected"):
        FormationSpec(edges=((0, 1),), offsets=((1.0, 0.0),), **base)
    with pytest.raises(ValueError, match="collision free"):
        FormationSpec(edges=((0, 1), (1, 2)), offsets=((0.1, 0.0), (1.0, 0.0)), **base)
    env = formation_v1.parallel_env(formation="square")
    env.reset(seed=0)
    acts = {a: np.zeros(2) for a in env.agents}
    acts["robot_2"] = np.array([np.nan, 0.0])
    with pytest.raises(ValueError, match="robot_2"):
        env.step(acts)
    batch = formation_v1.batched_env(2, formation="square")
    batch.reset(seed=0)
    bad = np.zeros((2, 4, 2))
    bad[1, 3, 0] = np.inf
    with pytest.raises(ValueError, match=r"actions\[1, 3\]"):
        batch.step(bad)


def test_out_of_range_actions_are_clipped_to_the_box() -> None:
    env = formation_v1.parallel_env(formation="square", obstacles=0)
    env.reset(seed=0)
    q0 = env.q
    env.step({a: np.array([5.0, 0.0]) for a in env.agents})
    moved = env.q - q0
    step = env.config.v_max * env.config.dt
    assert np.allclose(moved[:, 0], step) and np.allclose(moved[:, 1], 0.0)


def test_every_active_zone_is_kept_or_the_error_names_the_field() -> None:
    # nine robots 0.25 apart (inside each other's zones, 0.4) with one robot slot: the reset's sensing raises
    grid = np.stack(np.meshgrid(np.arange(3), np.arange(3)), axis=-1).reshape(-1, 2) * 0.25
    env = formation_v1.parallel_env(formation="grid", num_robots=9, max_sensed=1)
    with pytest.raises(ValueError, match="max_sensed=1"):
        env.reset(seed=0, options={"start": grid})
    env = formation_v1.parallel_env(formation="grid", num_robots=9, max_sensed=8)
    env.reset(seed=0, options={"start": grid})  # eight slots hold them all
    # two obstacles whose zones overlap: a table of one row is refused at construction, as RantzerNav-v1 does
    scene = {
        "arena": [[-3, -3], [3, 3]],
        "obstacles": [{"center": [0, 0], "radius": 0.3}, {"center": [0.75, 0], "radius": 0.3}],
    }
    with pytest.raises(ValueError, match="max_obstacles=1"):
        formation_v1.parallel_env(formation="square", scene=scene, max_obstacles=1)
    formation_v1.parallel_env(formation="square", scene=scene, max_obstacles=2).reset(seed=0)


def test_render_rgb_array() -> None:
    from pettingzoo.test import render_test

    render_test(functools.partial(formation_v1.env, formation="hexagon", obstacles=8, task="goal"))
    env = formation_v1.parallel_env(formation="square", obstacles=8, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.shape == (640, 640, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # walls, obstacles, robots drawn
    env.close()


def test_random_shape_is_new_each_episode_and_fits_the_slots() -> None:
    env = formation_v1.parallel_env(formation="random", num_robots=7, shape="random", task="goal", obstacles=10)
    env.reset(seed=0)
    first = (env.engine.desired[0].copy(), env.engine.edges_of(0), env.engine.goals[0].copy())
    env.reset()
    second = (env.engine.desired[0], env.engine.edges_of(0), env.engine.goals[0])
    assert not np.allclose(first[0], second[0]) and not np.allclose(first[2], second[2])
    env.reset(seed=0)
    assert np.array_equal(env.engine.desired[0], first[0]) and env.engine.edges_of(0) == first[1]
    narrow = formation_v1.parallel_env(formation="random", num_robots=7, shape="random", max_degree=1)
    with pytest.raises(ValueError, match="max_degree=1"):
        narrow.reset(seed=0)
