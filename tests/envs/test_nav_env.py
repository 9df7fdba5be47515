"""RantzerNav-v0, the single env: API conformance, determinism, pickling, reward terms and bad input."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rantzer_envs
from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.registration import NAV_IDS, register_envs
from rantzer_envs.scenes import NAV_PRESETS, paper_fig1

#: v0's table holds every obstacle, so its presets are those with at most K = 8 (not forest: a v1 scene).
V0_PRESETS = sorted(name for name in NAV_PRESETS if name != "forest")
VARIANTS = [("RantzerNav-v0", {})] + [("RantzerNav-v0", {"scene": name}) for name in V0_PRESETS]
VARIANTS += [(env_id, {}) for env_id in NAV_IDS if env_id != "RantzerNav-v0"]
VARIANTS += [("RantzerNav-v0", {"observation_mode": "lidar", "num_rays": 16})]
RENDERED = [("RantzerNav-v0", {"render_mode": mode, "render_size": 128}) for mode in ("rgb_array", "human")]


@pytest.fixture(autouse=True)
def _headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")


def rollout(env: gym.Env, seed: int, steps: int) -> list[tuple]:
    """Observations, rewards, flags and infos of a seeded random-action rollout with resets."""
    out = []
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out.append((obs.copy(), info["distance"]))
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        out.append((obs.copy(), reward, terminated, truncated, info["distance"], info["clearance"]))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs.copy(), info["distance"]))
    return out


def same(a: list[tuple], b: list[tuple]) -> bool:
    return len(a) == len(b) and all(
        len(x) == len(y) and all(np.array_equal(u, v) for u, v in zip(x, y)) for x, y in zip(a, b)
    )


@pytest.mark.parametrize(("env_id", "kwargs"), VARIANTS + RENDERED)
def test_checkers_pass_without_warnings(env_id: str, kwargs: dict) -> None:
    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_registration_is_idempotent_and_specs_are_complete() -> None:
    register_envs()
    register_envs()
    spec = gym.spec("RantzerNav-v0")
    assert spec.max_episode_steps == 1000
    assert spec.entry_point == "rantzer_envs.envs.nav.single:RantzerNavEnv"
    assert spec.vector_entry_point == "rantzer_envs.envs.nav.vector:RantzerNavVectorEnv"
    assert isinstance(gym.make("rantzer_envs:RantzerNav-v0").unwrapped, RantzerNavEnv)
    assert rantzer_envs.__version__


@pytest.mark.parametrize(("env_id", "kwargs"), VARIANTS)
def test_seeded_rollouts_are_deterministic(env_id: str, kwargs: dict) -> None:
    a = rollout(gym.make(env_id, **kwargs), seed=3, steps=300)
    b = rollout(gym.make(env_id, **kwargs), seed=3, steps=300)
    assert same(a, b)
    c = rollout(gym.make(env_id, **kwargs), seed=4, steps=300)
    if "scene" not in kwargs and env_id == "RantzerNav-v0":
        assert not same(a, c)  # random scenes differ between seeds


def test_random_scenes_change_per_reset_and_follow_seed() -> None:
    env = gym.make("RantzerNav-v0")
    env.reset(seed=0)
    first = env.unwrapped.scene
    env.reset()
    second = env.unwrapped.scene
    assert first != second
    env.reset(seed=0)
    assert env.unwrapped.scene == first
    assert len(first.obstacles) == 8


def test_pickle_round_trip_continues_identically() -> None:
    env = gym.make("RantzerNav-v0")
    env.reset(seed=5)
    for _ in range(10):
        env.step(np.array([0.3, -0.2], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        action = np.array([0.5, 0.1], dtype=np.float32)
        a = env.step(action)
        b = clone.step(action)
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
        if a[2] or a[3]:
            break


def test_info_and_reward_types_and_fresh_objects() -> None:
    env = gym.make("RantzerNav-v0")
    obs0, info0 = env.reset(seed=1)
    obs1, reward, terminated, truncated, info1 = env.step(np.zeros(2, dtype=np.float32))
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    for info in (info0, info1):
        assert set(info) == {"reward_terms", "is_success", "collision", "distance", "clearance"}
        assert type(info["is_success"]) is bool and type(info["collision"]) is bool
        assert type(info["distance"]) is float and type(info["clearance"]) is float
    assert info0["reward_terms"] is not info1["reward_terms"]
    assert obs0 is not obs1 and np.array_equal(obs0, obs1)  # zero action: nothing moves
    assert reward == pytest.approx(sum(info1["reward_terms"].values()))
    assert info1["reward_terms"]["time"] == -0.01


def test_reward_terms_progress_goal_and_collision() -> None:
    env = gym.make("RantzerNav-v0", scene="paper-fig1", reward_weights={"progress": 2.0, "goal": 5.0})
    _, info = env.reset(seed=0)
    d0 = info["distance"]
    _, _, _, _, info = env.step(np.array([0.0, 1.0], dtype=np.float32))  # straight at the goal
    assert info["reward_terms"]["progress"] == pytest.approx(2.0 * (d0 - info["distance"]))
    assert info["distance"] == pytest.approx(d0 - 0.1, abs=1e-3)
    # Collision: drive down into the wall at y = -4 from the start (0.05, -3).
    for _ in range(20):
        _, _, terminated, _, info = env.step(np.array([0.0, -1.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and info["collision"] and not info["is_success"]
    assert info["reward_terms"]["collision"] == -10.0
    assert env.unwrapped.position[1] > -4.0
    assert 0.0 < info["clearance"] < 1e-6


def test_goal_reached_terminates_with_success() -> None:
    env = gym.make("RantzerNav-v0", scene="paper-fig1", goal_tolerance=0.2)
    env.reset(seed=0, options={"start": (2.5, 3.0)})  # goal (0, 3), free line
    for _ in range(40):
        _, _, terminated, _, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and info["is_success"] and not info["collision"]
    assert info["reward_terms"]["goal"] == 10.0
    assert info["distance"] <= 0.2


def test_action_clipping_then_saturation_keeps_direction() -> None:
    env = gym.make("RantzerNav-v0", scene="paper-fig1", v_max=0.5, dt=0.2)
    env.reset(seed=0, options={"start": (-3.0, 2.0)})
    env.step(np.array([30.0, 40.0]))  # out of the box: clipped to (1, 1), then saturated to the unit disc
    q = env.unwrapped.position
    np.testing.assert_allclose(q - [-3.0, 2.0], [0.1 / np.sqrt(2), 0.1 / np.sqrt(2)], atol=1e-12)
    env.step(np.array([0.9, 0.9], dtype=np.float32))  # inside the box, outside the disc: direction kept
    q2 = env.unwrapped.position
    np.testing.assert_allclose(q2 - q, [0.1 / np.sqrt(2), 0.1 / np.sqrt(2)], atol=1e-7)
    env.step(np.array([0.3, 0.0], dtype=np.float32))  # inside the disc: used as is
    np.testing.assert_allclose(env.unwrapped.position - q2, [0.03, 0.0], atol=1e-7)


def test_reset_options_switch_scene_and_back() -> None:
    env = gym.make("RantzerNav-v0")
    env.reset(seed=0, options={"scene": "gap-trap"})
    assert env.unwrapped.scene.name == "gap-trap"
    env.reset()
    assert env.unwrapped.scene.name == "gap-trap"
    env.reset(options={"scene": None})
    assert env.unwrapped.scene.name == "random"


def test_fixed_scene_without_start_draws_a_free_start() -> None:
    scene = paper_fig1().with_start(None)
    env = gym.make("RantzerNav-v0", scene=scene)
    starts = set()
    for seed in range(5):
        env.reset(seed=seed)
        q = env.unwrapped.position
        assert np.all(scene.betas(q) >= scene.repulsion.d)
        starts.add(tuple(q))
    assert len(starts) == 5


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt": 0.0}, "dt"),
        ({"v_max": -1.0}, "v_max"),
        ({"goal_tolerance": float("nan")}, "goal_tolerance"),
        ({"max_obstacles": 0}, "max_obstacles"),
        ({"max_obstacles": 2, "scene": "paper-fig1"}, "max_obstacles"),
        ({"max_obstacles": 4}, "max_obstacles"),
        ({"sensing_range": 1.0}, "sensing_range"),
        ({"sensing_range": 1.0, "scene": "gap-trap"}, "sensing_range"),
        ({"observation_mode": "pixels"}, "observation_mode"),
        ({"reward_weights": {"speed": 1.0}}, "speed"),
        ({"reward_weights": {"goal": -1.0}}, "reward_weights.goal"),
        ({"random_scenes": {"num_obstacles": -1}}, "num_obstacles"),
        ({"random_scenes": {"narrow_gap_prob": 2.0}}, "narrow_gap_prob"),
        ({"random_scenes": {"num_obstacles": 3}, "scene": "gap-trap"}, "random_scenes"),
        ({"scene": "no-such-scene"}, "scene"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_bad_kwargs_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        gym.make("RantzerNav-v0", **kwargs)


def test_bad_render_mode_names_the_field() -> None:
    with pytest.raises(ValueError, match="render_mode"):
        RantzerNavEnv(render_mode="ascii")


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.array([np.nan, 0.0], dtype=np.float32), "finite"),
        (np.array([0.0, np.inf]), "finite"),
        (np.zeros(3, dtype=np.float32), "shape"),
        (np.zeros((1, 2), dtype=np.float32), "shape"),
        ([0.1], "shape"),
    ],
)
def test_bad_actions_raise(action: object, match: str) -> None:
    env = RantzerNavEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_bad_reset_options_raise() -> None:
    env = RantzerNavEnv(scene="paper-fig1")
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"goal": (0, 0)})
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"start": (0.0, 0.0)})  # the centre of the middle obstacle
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"start": (0.0, 4.0)})  # on the wall


def test_sensing_range_covers_every_active_zone_and_table_is_sorted() -> None:
    env = RantzerNavEnv(scene="paper-fig1")
    scene = env.scene
    assert env.sensing_range == pytest.approx(float(max(scene.zone_radii())) + 0.1)
    obs, _ = env.reset(options={"start": (0.55, -0.9)})
    fields = env.layout.decode(obs)
    valid = fields["obstacle_valid"]
    q = env.position
    betas = scene.betas(q)
    assert valid.sum() == np.count_nonzero(np.linalg.norm(scene.centers - q, axis=1) <= env.sensing_range)
    assert valid.sum() >= np.count_nonzero(betas < scene.repulsion.d)
    dist = np.linalg.norm(fields["obstacle_offset"][valid], axis=1)
    assert np.all(np.diff(dist) >= 0)
    np.testing.assert_allclose(fields["obstacle_radius"][valid], 0.5)
    assert np.all(obs[2 + 4 * int(valid.sum()) :] == 0)
    np.testing.assert_allclose(fields["goal"], np.array(scene.goal) - q, atol=1e-6)


def test_scene_from_a_file_and_from_an_object(tmp_path) -> None:
    from rantzer_envs.scenes.io import dump, nav_scene_to_dict

    path = tmp_path / "fig1.yaml"
    dump(nav_scene_to_dict(paper_fig1()), path)
    from_file = gym.make("RantzerNav-v0", scene=str(path))
    from_object = gym.make("RantzerNav-v0", scene=paper_fig1())
    a = rollout(from_file, seed=0, steps=50)
    b = rollout(from_object, seed=0, steps=50)
    c = rollout(gym.make("RantzerNav-v0", scene="paper-fig1"), seed=0, steps=50)
    assert same(a, b) and same(a, c)
    assert pickle.loads(pickle.dumps(from_object)).unwrapped.scene == paper_fig1()
    with pytest.raises(ValueError, match="scene file"):
        gym.make("RantzerNav-v0", scene=str(tmp_path / "missing.yaml"))


def test_lidar_ranges_are_exact_distances_to_surfaces() -> None:
    env = RantzerNavEnv(scene="paper-fig1", observation_mode="lidar", num_rays=4, lidar_range=5.0)
    obs, _ = env.reset(options={"start": (0.0, -2.0)})
    fields = env.layout.decode(obs)
    # Rays at 0, 90, 180, 270 degrees: right wall at x=4, middle obstacle surface at y=-0.5, left wall, floor.
    np.testing.assert_allclose(fields["lidar"], [4.0, 1.5, 4.0, 2.0], atol=1e-6)
    np.testing.assert_allclose(fields["goal"], [0.0, 5.0], atol=1e-6)
    assert env.observation_space.contains(obs)


def test_switching_to_random_scenes_must_fit_the_built_spaces() -> None:
    env = RantzerNavEnv(scene="paper-fig1")
    with pytest.raises(ValueError, match="sensing_range"):
        env.reset(options={"scene": None})  # fig1's zones are smaller than the random scenes' ones
    env = RantzerNavEnv(scene="paper-fig1", sensing_range=2.0)
    with pytest.raises(ValueError, match="observation bound"):
        env.reset(options={"scene": None})  # arena side 8 < the random arenas' 10
    random = RantzerNavEnv(random_scenes={"num_obstacles": 4})
    random.reset(seed=0, options={"scene": "paper-fig1"})
    random.reset(seed=0, options={"scene": None})
    assert random.scene is not None and random.scene.name == "random" and len(random.scene.obstacles) == 4
