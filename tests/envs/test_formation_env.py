"""formation_v0 behaviour: observations, rewards, episode end, actions, validation and rendering."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from rantzer_envs import formation_v0
from rantzer_envs.core.formation import attractive_potential, gamma, local_errors, sensed_mask
from rantzer_envs.envs.formation.config import max_sensed_bound
from rantzer_envs.envs.formation.physics import SensingOverflowError
from rantzer_envs.scenes.io import dump

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def _zero(env: Any) -> dict[str, np.ndarray]:
    return {a: np.zeros(2, np.float32) for a in env.agents}


@pytest.mark.parametrize("num_robots", [12, 30])  # the small-N (dense) and the KD-tree paths
def test_observation_fields_match_the_core(num_robots: int) -> None:
    env = formation_v0.parallel_env(formation="random", num_robots=num_robots)
    spec = env.config.spec
    obs, _ = env.reset(seed=1, options={"start": 0.45 * spec.desired})  # crowded: robots sense others
    rng = np.random.default_rng(0)
    sensed = 0
    for _ in range(30):
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        q = env.q
        local = env.layout.decode(np.stack([obs[a] for a in env.possible_agents]))
        np.testing.assert_allclose(local.errors, local_errors(q, spec.table), atol=1e-6 * env.config.length_scale)
        np.testing.assert_array_equal(local.neighbour_valid, spec.table.valid)
        mask = sensed_mask(q, spec.sensing_range)
        np.testing.assert_array_equal(local.sensed_valid.sum(axis=1), mask.sum(axis=1))
        sensed += int(mask.sum())
        for i in range(spec.num_robots):
            expect = q[mask[i]] - q[i]
            expect = expect[np.argsort(np.linalg.norm(expect, axis=1))]
            k = len(expect)
            np.testing.assert_allclose(local.sensed[i, :k], expect, atol=1e-6 * env.config.length_scale)
    assert sensed > 0


def test_state_holds_positions_and_desired_shape() -> None:
    env = formation_v0.parallel_env(formation="hexagon")
    env.reset(seed=0)
    state = env.state()
    assert state.shape == env.state_space.shape == (24,)
    scale = env.config.length_scale
    np.testing.assert_allclose(state[:12].reshape(6, 2) * scale, env.q, rtol=1e-6)
    np.testing.assert_allclose(state[12:].reshape(6, 2) * scale, env.config.spec.desired, atol=1e-6)


@pytest.mark.parametrize("reward", ["agent", "team"])
def test_reward_terms_are_the_decrease_of_gamma(reward: str) -> None:
    env = formation_v0.parallel_env(formation="grid", num_robots=9, reward=reward)
    spec = env.config.spec
    scale2 = env.config.length_scale**2
    env.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(20):
        before = env.q.copy()
        _, rew, _, _, infos = env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        after = env.q
        if reward == "agent":
            expect = (gamma(before, spec.table, 1.0) - gamma(after, spec.table, 1.0)) / scale2
        else:
            drop = attractive_potential(before, spec.edge_array, spec.offset_array, 1.0)
            drop -= attractive_potential(after, spec.edge_array, spec.offset_array, 1.0)
            expect = np.full(spec.num_robots, drop / (spec.num_robots * scale2))
        for k, a in enumerate(env.possible_agents):
            terms = infos[a]["reward_terms"]
            assert set(terms) == {"formation", "collision", "success"}
            assert terms["formation"] == pytest.approx(expect[k], abs=1e-9)
            assert rew[a] == pytest.approx(sum(terms.values()))
        if not env.agents:
            break


def test_success_terminates_every_agent() -> None:
    env = formation_v0.parallel_env(formation="triangle", success_bonus=3.0)
    desired = env.config.spec.desired + np.array([5.0, -2.0])
    _, infos = env.reset(seed=0, options={"start": desired})
    assert all(info["is_success"] for info in infos.values())
    _, _, term, trunc, infos = env.step(_zero(env))
    assert all(term.values()) and not any(trunc.values())
    assert all(info["is_success"] and info["reward_terms"]["success"] == 3.0 for info in infos.values())
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_collision_ends_the_episode_for_all_and_flags_the_pair() -> None:
    env = formation_v0.parallel_env(formation="square", v_max=1e6, dt=0.05, collision_penalty=2.0)
    spec = env.config.spec
    start = spec.desired.copy()
    start[0] = start[1] + np.array([0.25, 0.0])  # robots 0 and 1 close, facing each other on x
    env.reset(seed=0, options={"start": start})
    acts = _zero(env)
    acts["robot_0"] = np.array([-1.0, 0.0], np.float32)
    _, _, term, _, infos = env.step(acts)
    assert all(term.values())
    assert all(info["collision"] for info in infos.values())
    assert [infos[a]["agent_collided"] for a in env.possible_agents] == [True, True, False, False]
    assert infos["robot_0"]["reward_terms"]["collision"] == -2.0
    assert infos["robot_2"]["reward_terms"]["collision"] == 0.0
    gap = np.linalg.norm(env.q[0] - env.q[1]) - 2 * spec.robot_radius
    assert 0 < gap < 1e-6


def test_truncation_at_max_cycles() -> None:
    env = formation_v0.parallel_env(formation="square", max_cycles=7)
    env.reset(seed=0)
    for t in range(7):
        _, _, term, trunc, _ = env.step(_zero(env))
        assert all(trunc.values()) == (t == 6)
        assert not any(term.values())
    assert env.agents == []


def test_actions_are_clipped_then_norm_saturated() -> None:
    env = formation_v0.parallel_env(formation="square", dt=0.01, v_max=2.0)
    env.reset(seed=0)
    before = env.q.copy()
    acts = {
        "robot_0": np.array([3.0, 4.0]),
        "robot_1": np.array([0.3, -0.4]),
        "robot_2": np.array([-1.0, 0.0]),
        "robot_3": np.array([0.9, 0.9]),
    }
    env.step(acts)
    step = env.q - before
    s = 0.01 * 2.0
    np.testing.assert_allclose(step[0], s * np.array([1.0, 1.0]) / np.sqrt(2))
    np.testing.assert_allclose(step[1], s * np.array([0.3, -0.4]))
    np.testing.assert_allclose(step[2], s * np.array([-1.0, 0.0]))
    np.testing.assert_allclose(step[3], s * np.array([0.9, 0.9]) / np.hypot(0.9, 0.9))


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.array([np.nan, 0.0]), "robot_2"),
        (np.array([np.inf, 0.0]), "robot_2"),
        (np.zeros(3), r"robot_2.*shape"),
        (np.zeros((2, 1)), r"robot_2.*shape"),
        ("up", "robot_2"),
    ],
)
def test_bad_actions_name_the_agent(bad: Any, match: str) -> None:
    env = formation_v0.parallel_env(formation="square")
    env.reset(seed=0)
    acts: dict[str, Any] = _zero(env)
    acts["robot_2"] = bad
    with pytest.raises(ValueError, match=match):
        env.step(acts)


def test_missing_or_extra_agents_are_errors() -> None:
    env = formation_v0.parallel_env(formation="square")
    env.reset(seed=0)
    acts = _zero(env)
    del acts["robot_1"]
    with pytest.raises(ValueError, match="robot_1"):
        env.step(acts)
    acts = {**_zero(env), "robot_9": np.zeros(2)}
    with pytest.raises(ValueError, match="robot_9"):
        env.step(acts)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"formation": "nope"}, "formation"),
        ({"formation": 3}, "formation"),
        ({"colour": "red"}, "colour"),
        ({"reward": "global"}, "reward"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"v_max": -1.0}, "v_max"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"max_cycles": 2.5}, "max_cycles"),
        ({"success_tolerance": 0}, "success_tolerance"),
        ({"collision_penalty": -1}, "collision_penalty"),
        ({"max_sensed": 0}, "max_sensed"),
        ({"max_sensed": 4}, "max_sensed"),
        ({"start": "middle"}, "start"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"formation": "square", "num_robots": 9}, "num_robots"),
        ({"formation": "square", "start": "spec"}, "start"),
        ({"formation_seed": -3}, "formation_seed"),
    ],
)
def test_bad_kwargs_name_the_field(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        formation_v0.parallel_env(**kwargs)


def test_bad_start_option() -> None:
    env = formation_v0.parallel_env(formation="square")
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"start": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="overlap"):
        env.reset(options={"start": np.zeros((4, 2)) + np.arange(4)[:, None] * 0.1})


def test_default_max_sensed_cannot_be_exceeded_and_smaller_k_errors() -> None:
    spec_env = formation_v0.parallel_env(formation="grid", num_robots=100)
    spec = spec_env.config.spec
    k = max_sensed_bound(spec.sensing_range, spec.robot_radius, spec.num_robots)
    assert spec_env.config.max_sensed == k == 24
    # densest hexagonal packing at contact: every robot senses fewer than K robots
    r = spec.robot_radius * (1 + 1e-9)
    pts = np.array([[2 * r * (a + 0.5 * b), 2 * r * b * np.sqrt(3) / 2] for a in range(10) for b in range(10)])
    spec_env.reset(options={"start": pts})
    env = formation_v0.parallel_env(formation="grid", num_robots=100, max_sensed=3)
    with pytest.raises(SensingOverflowError, match="max_sensed=3"):
        env.reset(options={"start": pts})


def test_start_modes() -> None:
    spec_start = formation_v0.parallel_env(formation="paper-fig2")
    spec_start.reset(seed=0)
    np.testing.assert_array_equal(spec_start.q, np.array(spec_start.config.spec.start))
    rand = formation_v0.parallel_env(formation="paper-fig2", start="random")
    rand.reset(seed=0)
    q0 = rand.q.copy()
    rand.reset(seed=1)
    assert not np.allclose(q0, rand.q)
    arena = np.array(rand.config.spec.arena)
    assert np.all(rand.q >= arena[0]) and np.all(rand.q <= arena[1])
    d = np.linalg.norm(rand.q[:, None] - rand.q[None], axis=2) + np.eye(4)
    assert d.min() >= rand.config.zone_radius


def test_pymunk_world_follows_the_env() -> None:
    env = formation_v0.parallel_env(formation="hexagon")
    env.reset(seed=0)
    env.step({a: np.array([0.5, 0.1], np.float32) for a in env.agents})
    np.testing.assert_allclose(env.world.positions, env.q)
    assert env.world.robots_near(0, 100.0) == [1, 2, 3, 4, 5]


def test_rgb_render_draws_robots_and_ghost(tmp_path: Path) -> None:
    env = formation_v0.parallel_env(formation="hexagon", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.shape == (640, 640, 3) and frame.dtype == np.uint8
    colours = {tuple(c) for c in frame.reshape(-1, 3)[::7]}
    assert (40, 90, 200) in colours  # robots
    assert (90, 170, 90) in colours  # ghost and its edges
    import pygame

    pygame.image.save(pygame.surfarray.make_surface(frame.transpose(1, 0, 2)), str(tmp_path / "frame.png"))
    assert (tmp_path / "frame.png").stat().st_size > 1000
    env.close()
    assert formation_v0.parallel_env(formation="square").render() is None


def test_human_render_opens_a_window_and_returns_none() -> None:
    env = formation_v0.parallel_env(formation="triangle", render_mode="human")
    env.reset(seed=0)
    _, _, _, _, infos = env.step(_zero(env))
    assert env.render() is None and "robot_0" in infos
    env.close()


def _formation_file(tmp_path: Path, **overrides: Any) -> Path:
    data: dict[str, Any] = {
        "name": "pair",
        "robot_radius": 0.1,
        "edges": [[0, 1], [1, 2]],
        "desired": [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]],
        "sensing_range": 0.4,
        "repulsion": {"k_r": 0.001, "c": 0.04, "d": 0.12},
        "arena": [[-2.0, -2.0], [4.0, 2.0]],
    }
    data.update(overrides)
    path = tmp_path / "formation.yaml"
    dump(data, path)
    return path


def test_formation_files_are_validated_naming_the_field(tmp_path: Path) -> None:
    env = formation_v0.parallel_env(formation=str(_formation_file(tmp_path)))
    assert env.config.spec.num_robots == 3 and env.config.length_scale == pytest.approx(1.0)
    parallel_api_test(env, num_cycles=50)
    with pytest.raises(ValueError, match="disconnected"):
        formation_v0.parallel_env(formation=_formation_file(tmp_path, edges=[[0, 1]]))
    close = [[0.0, 0.0], [0.3, 0.0], [1.3, 0.0]]  # robots 0 and 1 inside the repulsion zone at Phi
    with pytest.raises(ValueError, match="allow_active_repulsion"):
        formation_v0.parallel_env(formation=_formation_file(tmp_path, desired=close))
    opted = formation_v0.parallel_env(formation=_formation_file(tmp_path, desired=close, allow_active_repulsion=True))
    assert opted.config.spec.allow_active_repulsion
    with pytest.raises(ValueError, match="sensing_range"):
        formation_v0.parallel_env(formation=_formation_file(tmp_path, sensing_range=0.2))
    with pytest.raises(ValueError, match="colour"):
        formation_v0.parallel_env(formation=_formation_file(tmp_path, colour="red"))
    with pytest.raises(ValueError, match="arena"):
        formation_v0.parallel_env(formation=_formation_file(tmp_path, arena=None), start="random")
