"""The batched formation_v1 engine equals parallel_env copies row by row; contacts are exact and hold back only
the touching robots."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rantzer_envs import formation_v1

FIELD = {"num_obstacles": 12, "half_size": 3.0, "min_start_goal": 2.0}
CASES = [
    {"formation": "square", "obstacles": FIELD, "max_cycles": 40, "dt": 0.05},
    {"formation": "random", "num_robots": 6, "shape": "random", "task": "goal", "obstacles": FIELD, "max_cycles": 30,
     "dt": 0.05},
    {"formation": "hexagon", "obstacles": FIELD, "observation": "lidar", "max_cycles": 35, "reward": "team",
     "dt": 0.05},
    {"formation": "grid", "num_robots": 30, "obstacles": {"num_obstacles": 60, "half_size": 5.0}, "max_cycles": 25,
     "dt": 0.05},
    {"formation": "square", "obstacles": {"num_obstacles": 10, "half_size": 2.5}, "terminate_on_collision": True,
     "dt": 0.05},
]  # fmt: skip


def _crowding_actions(positions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Actions ``(..., N, 2)`` that drive the robots towards each other (contacts) plus noise, some out of range."""
    centre = positions.mean(axis=-2, keepdims=True)
    push = centre - positions
    push /= np.maximum(np.linalg.norm(push, axis=-1, keepdims=True), 1e-9)
    return push * 1.5 + rng.uniform(-1.0, 1.0, positions.shape)


@pytest.mark.parametrize("kwargs", CASES, ids=lambda k: "-".join(f"{a}={b}" for a, b in k.items() if a != "obstacles"))
def test_batched_rows_equal_parallel_copies(kwargs: dict[str, Any]) -> None:
    b, seed, steps = 3, 11, 90
    batch = formation_v1.batched_env(b, **kwargs)
    copies = [formation_v1.parallel_env(**kwargs) for _ in range(b)]
    obs, _ = batch.reset(seed=seed)
    for k, env in enumerate(copies):
        o, _ = env.reset(seed=seed + k)
        assert np.array_equal(obs[k], np.stack([o[a] for a in env.possible_agents]))
    assert np.array_equal(batch.state()[1], copies[1].state())
    rng = np.random.default_rng(0)
    contacts = ends = 0
    for _ in range(steps):
        act = _crowding_actions(batch.positions, rng)
        obs, rew, term, trunc, info = batch.step(act)
        for k, env in enumerate(copies):
            if info["reset"][k]:
                o, _ = env.reset()
                assert np.array_equal(obs[k], np.stack([o[a] for a in env.possible_agents]))
                assert not (term[k] or trunc[k]) and np.all(rew[k] == 0.0)
                continue
            o, r, te, tr, inf = env.step({a: act[k, i] for i, a in enumerate(env.possible_agents)})
            agents = env.possible_agents
            assert np.array_equal(obs[k], np.stack([o[a] for a in agents]))
            assert np.allclose(rew[k], [r[a] for a in agents], rtol=0, atol=1e-12)
            assert bool(term[k]) == te[agents[0]] and bool(trunc[k]) == tr[agents[0]]
            assert info["collision"][k].tolist() == [inf[a]["agent_collided"] for a in agents]
            assert np.array_equal(batch.positions[k], env.q)
            contacts += int(info["collision"][k].sum())
            ends += int(term[k] or trunc[k])
    assert contacts > 0 and ends > 0  # the comparison covered contacts and resets


def test_reset_rows_equals_parallel_reset() -> None:
    kwargs = {"formation": "square", "task": "goal", "obstacles": 8, "max_cycles": 5}
    batch = formation_v1.batched_env(4, autoreset=False, **kwargs)
    batch.reset(seed=2)
    for _ in range(5):
        *_, trunc, _ = batch.step(np.zeros((4, 4, 2)))
    assert trunc.all()
    mask = np.array([True, False, True, False])
    obs = batch.reset_rows(mask)
    env = formation_v1.parallel_env(**kwargs)
    env.reset(seed=2)
    o, _ = env.reset()  # the second episode of row 0's generator
    assert np.array_equal(obs[0], np.stack([o[a] for a in env.possible_agents]))
    obs2 = batch.reset_rows(np.array([False, True, False, False]), seed=40)
    o, _ = env.reset(seed=41)
    assert np.array_equal(obs2[1], np.stack([o[a] for a in env.possible_agents]))


def test_touching_robots_are_held_back_and_the_others_move_on() -> None:
    start = np.array([[-0.3, 0.0], [0.3, 0.0], [-2.0, 1.5], [2.0, -1.5]])
    env = formation_v1.parallel_env(formation="square", obstacles=0, collision_penalty=2.5)
    env.reset(seed=0, options={"start": start})
    toward = {"robot_0": [1.0, 0.0], "robot_1": [-1.0, 0.0], "robot_2": [0.0, 1.0], "robot_3": [0.0, -1.0]}
    step = env.config.v_max * env.config.dt
    hit = None
    for t in range(200):
        q0 = env.q
        _, rew, term, _, info = env.step({a: np.array(v) for a, v in toward.items()})
        assert not any(term.values())  # a contact does not end the episode
        if info["robot_0"]["agent_collided"]:
            hit = t
            q = env.q
            assert info["robot_1"]["agent_collided"] and not info["robot_2"]["agent_collided"]
            assert rew["robot_0"] <= -2.5 + 1.0 and info["robot_0"]["reward_terms"]["collision"] == -2.5
            assert np.allclose(q[2:] - q0[2:], [[0.0, step], [0.0, -step]])  # the others moved on
            assert np.linalg.norm(q[0] - q[1]) > 2 * env.config.spec.robot_radius
            break
    assert hit is not None
    ends = formation_v1.parallel_env(formation="square", obstacles=0, terminate_on_collision=True)
    ends.reset(seed=0, options={"start": start})
    for _ in range(200):
        _, _, term, _, info = ends.step({a: np.array(v) for a, v in toward.items()})
        if info["robot_0"]["agent_collided"]:
            assert all(term.values()) and not ends.agents
            break
    else:
        pytest.fail("no contact")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), speed=st.floats(0.5, 4.0))
def test_never_inside_an_obstacle_another_robot_or_outside_the_arena(seed: int, speed: float) -> None:
    batch = formation_v1.batched_env(
        4, formation="random", num_robots=8, shape="random", obstacles={"num_obstacles": 25, "half_size": 3.0},
        max_cycles=60, v_max=speed, dt=0.05,
    )  # fmt: skip
    batch.reset(seed=seed)
    rng = np.random.default_rng(seed)
    r_a = batch.config.spec.robot_radius
    (x0, y0), (x1, y1) = batch.config.arena
    for _ in range(60):
        q = batch.positions
        obstacles = batch.obstacles
        # towards the nearest obstacle, each other, and noise: contacts of every kind
        diff = obstacles[:, None, :, 0:2] - q[:, :, None, :]
        near = np.take_along_axis(diff, np.argmin(np.linalg.norm(diff, axis=-1), axis=-1)[..., None, None], 2)[:, :, 0]
        act = near + _crowding_actions(q, rng)
        batch.step(act)
        q = batch.positions
        gap = np.linalg.norm(q[:, :, None, :] - obstacles[:, None, :, 0:2], axis=-1) - obstacles[:, None, :, 2] - r_a
        assert gap.min() > 0.0
        assert (q[..., 0] - r_a > x0).all() and (q[..., 0] + r_a < x1).all()
        assert (q[..., 1] - r_a > y0).all() and (q[..., 1] + r_a < y1).all()
        pair = np.linalg.norm(q[:, :, None, :] - q[:, None, :, :], axis=-1) + np.eye(8) * 10
        assert pair.min() > 2 * r_a
