"""The native batched RantzerNav: same observations, rewards and flags as a SyncVectorEnv of single envs."""

from __future__ import annotations

import dataclasses
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from rantzer_envs.envs.nav.legacy_v0.sampler import layout_scene, sample_layout
from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.scenes.presets import nav_scene
from rantzer_envs.scenes.sampling import draw_free_points, draw_scenes, scene_free_space

ENV_ID = "rantzer_envs:RantzerNav-v0"
CASES = [
    {},
    {"scene": "paper-fig1"},
    {"scene": "gap-trap"},
    {"scene": "paper-fig1-narrow", "dt": 0.3, "v_max": 2.0},
    {"random_scenes": {"num_obstacles": 5, "robot_radius": 0.2, "narrow_gap_prob": 0.8}},
    {"random_scenes": {"num_obstacles": 3, "disjoint_zones": True}, "max_obstacles": 4},
    {"progress_metric": "geodesic"},
    {"progress_metric": "geodesic", "scene": "gap-trap", "geodesic_resolution": 0.05},
]


def pair(num_envs: int, **kwargs: object) -> tuple[gym.vector.VectorEnv, gym.vector.VectorEnv]:
    sync = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="sync", **kwargs)
    native = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    return sync, native


def test_make_vec_builds_the_native_env_with_declared_autoreset() -> None:
    env = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(env, RantzerNavVectorEnv)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert env.max_episode_steps == 1000
    single = gym.make(ENV_ID)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 34) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("kwargs", CASES)
def test_same_trajectories_as_sync_vector_env(kwargs: dict) -> None:
    sync, native = pair(8, **kwargs)
    o1, i1 = sync.reset(seed=11)
    o2, i2 = native.reset(seed=11)
    np.testing.assert_array_equal(o1, o2)
    assert i1.keys() == i2.keys()
    rng = np.random.default_rng(1)
    dones = collisions = 0
    for t in range(600):
        actions = rng.uniform(-1.5, 1.5, (8, 2)).astype(np.float32)
        if t % 50 == 0:
            actions[0] = [1e6, -1e6]  # extreme: saturated to the unit disc
        s1 = sync.step(actions)
        s2 = native.step(actions)
        np.testing.assert_allclose(s2[0], s1[0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(s2[1], s1[1], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(s2[2], s1[2])
        np.testing.assert_array_equal(s2[3], s1[3])
        for key in ("is_success", "collision", "_is_success"):
            np.testing.assert_array_equal(s2[4][key], s1[4][key])
        for key in ("distance", "clearance"):
            np.testing.assert_allclose(s2[4][key], s1[4][key], rtol=0, atol=1e-9)
        for name in ("progress", "time", "goal", "collision"):
            np.testing.assert_allclose(s2[4]["reward_terms"][name], s1[4]["reward_terms"][name], atol=1e-9)
        dones += int(np.sum(s1[2] | s1[3]))
        collisions += int(np.sum(s1[4]["collision"]))
    assert dones > 5 and collisions > 0  # autoreset and the collision path were exercised


def test_truncation_matches_time_limit() -> None:
    sync, native = pair(3, scene="paper-fig1", max_episode_steps=7)
    sync.reset(seed=0)
    native.reset(seed=0)
    zero = np.zeros((3, 2), dtype=np.float32)
    for t in range(16):
        s1 = sync.step(zero)
        s2 = native.step(zero)
        np.testing.assert_array_equal(s1[3], s2[3])
        np.testing.assert_array_equal(s1[0], s2[0])
        assert bool(s2[3].all()) == (t in (6, 14))


def test_rows_play_the_episodes_the_sampler_draws_for_their_seeds() -> None:
    """Row ``i`` plays the episode :func:`draw_scenes` draws from its seed, and a single env given that
    episode plays it alike (flags exact, values to 1e-12)."""
    native = RantzerNavVectorEnv(num_envs=3, version=1, max_episode_steps=30)
    obs, _ = native.reset(seed=[5, 9, 5])
    spec = native.config.random_scenes
    for i, seed in enumerate([5, 9, 5]):
        drawn = draw_scenes([np.random.default_rng(seed)], spec, native.config.max_obstacles)
        assert native.scene_at(i) == drawn.scene(0, spec)
    assert native.scene_at(0) == native.scene_at(2) != native.scene_at(1)
    singles = [RantzerNavEnv(version=1) for _ in range(3)]
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=0, options={"scene": native.scene_at(i)})  # the episode, given
        np.testing.assert_allclose(o, obs[i], rtol=0, atol=1e-12)
    rng = np.random.default_rng(1)
    for _ in range(25):
        a = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        o, r, term, trunc, _ = native.step(a)
        for i, env in enumerate(singles):
            oi, ri, ti, _, _ = env.step(a[i])
            assert ti == term[i]
            np.testing.assert_allclose(oi, o[i], rtol=0, atol=1e-12)
            np.testing.assert_allclose(ri, r[i], rtol=0, atol=1e-12)
        if term.any() or trunc.any():
            break


def test_v0_rows_see_the_scenes_of_v0_single_envs_seeded_alike() -> None:
    """RantzerNav-v0 keeps its rule: row ``i`` seeded ``seed + i`` holds the scene of a v0 single env seeded so."""
    native = RantzerNavVectorEnv(num_envs=3, version=0)
    native.reset(seed=[5, 9, 5])
    for i, seed in enumerate([5, 9, 5]):
        single = RantzerNavEnv(version=0)
        single.reset(seed=seed)
        assert native.scene_at(i) == single.scene
    assert native.scene_at(0) == native.scene_at(2) != native.scene_at(1)


@pytest.mark.parametrize(("version", "fixed"), [(0, False), (1, False), (1, True)])
def test_a_rows_episodes_do_not_depend_on_when_or_with_whom_it_resets(version: int, fixed: bool) -> None:
    """Row ``i``'s ``k``-th episode is the ``k``-th draw of :func:`draw_scenes` (or, in a fixed scene without a
    start, of :func:`draw_free_points`; version 0: of its own ``sample_layout``) from its seed, whatever rows
    reset with it (the batched env draws episodes ahead, for many rows at once)."""
    seeds = [11, 12, 13, 14]
    scene = dataclasses.replace(nav_scene("paper-fig1"), start=None) if fixed else None
    env = RantzerNavVectorEnv(num_envs=4, version=version, scene=scene)
    spec = env.config.random_scenes
    expected = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        if version == 0:
            expected.append([layout_scene(sample_layout(rng, spec), spec) for _ in range(6)])
        elif scene is None:
            expected.append([draw_scenes([rng], spec, env.config.max_obstacles).scene(0, spec) for _ in range(6)])
        else:
            space = scene_free_space(scene, scene.arena or env.rows._scene_arena(scene))
            expected.append([tuple(draw_free_points([rng], space, "x")[0]) for _ in range(6)])

    def episode(i: int) -> object:
        return env.scene_at(i) if scene is None else tuple(env.positions[i])

    env.reset(seed=seeds)
    played: list[list[object]] = [[episode(i)] for i in range(4)]
    masks = [[1, 0, 0, 0], [1, 1, 0, 0], [0, 0, 1, 1], [1, 0, 0, 1], [0, 1, 1, 1], [0, 0, 0, 1], [1, 1, 1, 0]]
    masks += [[0, 1, 0, 0], [0, 0, 1, 0], [1, 0, 1, 0]]
    for mask in masks:
        env.reset(options={"reset_mask": np.array(mask, dtype=bool)})
        for i in np.flatnonzero(mask):
            played[i].append(episode(int(i)))
    for i in range(4):
        assert played[i] == expected[i][: len(played[i])]
        assert len(played[i]) >= 5


def test_seeded_rollouts_are_deterministic_and_pickle() -> None:
    def run(env: RantzerNavVectorEnv) -> list[np.ndarray]:
        rng = np.random.default_rng(3)
        return [env.step(rng.uniform(-1, 1, (5, 2)).astype(np.float32))[0] for _ in range(200)]

    a = RantzerNavVectorEnv(num_envs=5)
    b = RantzerNavVectorEnv(num_envs=5)
    a.reset(seed=2)
    b.reset(seed=2)
    clone = pickle.loads(pickle.dumps(b))
    ra, rb, rc = run(a), run(b), run(clone)
    assert all(np.array_equal(x, y) and np.array_equal(x, z) for x, y, z in zip(ra, rb, rc))


def test_reset_option_switches_every_row() -> None:
    env = RantzerNavVectorEnv(num_envs=2)
    env.reset(seed=0, options={"scene": "gap-trap"})
    assert env.scene_at(0).name == env.scene_at(1).name == "gap-trap"
    np.testing.assert_array_equal(env.positions, [[0.0, 1.0], [0.0, 1.0]])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps"),
        ({"num_envs": 2, "observation_mode": "lidar", "version": 0}, "observation_mode"),  # v0: table only
        ({"num_envs": 2, "render_mode": "rgb_array"}, "render_mode"),
        ({"num_envs": 2, "dt": -1.0}, "dt"),
        ({"num_envs": 2, "scene": "nowhere"}, "scene"),
        ({"num_envs": 2, "progress_metric": "manhattan"}, "progress_metric"),
        ({"num_envs": 2, "geodesic_resolution": 0.0}, "geodesic_resolution"),
    ],
)
def test_bad_arguments_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        RantzerNavVectorEnv(**kwargs)


def test_bad_actions_and_seeds_raise() -> None:
    env = RantzerNavVectorEnv(num_envs=3)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((3, 2)))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((2, 2)))
    bad = np.zeros((3, 2))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"rows \[1\]"):
        env.step(bad)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"start": (0, 0)})


def test_nearest_first_order_is_exact_for_ties_and_near_ties() -> None:
    from rantzer_envs.world.row_sort import nearest_first as _nearest_first

    rng = np.random.default_rng(0)
    keys = rng.uniform(0.0, 4.0, (8, 300))
    keys[3, :100] = keys[5, :100]  # exact ties: slot order
    keys[6, 100:200] = np.nextafter(keys[2, 100:200], np.inf)  # one ulp apart: value order
    keys[1, 100:200] = np.nextafter(keys[2, 100:200], -np.inf)
    keys[:, 200:] = np.where(rng.uniform(size=(8, 100)) < 0.5, np.inf, keys[:, 200:])  # unsensed slots
    order = _nearest_first(np.ascontiguousarray(keys.T)) % 8
    for b in range(300):
        expected = sorted(range(8), key=lambda k: (keys[k, b], k))
        assert order[b].tolist() == expected


def test_step_does_not_modify_the_callers_actions() -> None:
    env = RantzerNavVectorEnv(num_envs=2)
    env.reset(seed=0)
    actions = np.array([[3.0, 4.0], [0.1, 0.2]])
    env.step(actions)
    np.testing.assert_array_equal(actions, [[3.0, 4.0], [0.1, 0.2]])


def test_switching_scenes_keeps_custom_random_scenes_valid() -> None:
    env = RantzerNavVectorEnv(num_envs=2, random_scenes={"num_obstacles": 4})
    env.reset(seed=0, options={"scene": "gap-trap"})
    env.reset(seed=0, options={"scene": None})
    assert len(env.scene_at(1).obstacles) == 4
    fixed = RantzerNavVectorEnv(num_envs=2, scene="paper-fig1", sensing_range=2.0)
    with pytest.raises(ValueError, match="observation bound"):
        fixed.reset(options={"scene": None})


def test_reset_mask_resets_only_the_masked_rows() -> None:
    env = gym.make_vec("rantzer_envs:RantzerNav-v0", num_envs=3, vectorization_mode="vector_entry_point")
    env.reset(seed=5)
    env.step(np.full((3, 2), 0.3, dtype=np.float32))
    moved, *_ = env.step(np.full((3, 2), 0.3, dtype=np.float32))
    mask = np.array([False, True, False])
    obs, _ = env.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(obs[~mask], moved[~mask])
    assert not np.array_equal(obs[1], moved[1])
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.array([True, False])})
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": mask, "scene": "paper-fig1"})
    env.close()


@pytest.mark.parametrize("version", [0, 1])
def test_rows_play_the_episodes_they_are_given(version: int) -> None:
    """``reset(options={"episodes": ...})``: each reset row plays the scene and start given (as a row that drew
    them does), and keeps its own draws for its next episodes."""
    drawn = RantzerNavVectorEnv(num_envs=3, version=version)
    obs, _ = drawn.reset(seed=[7, 8, 9])
    episodes = [drawn.scene_at(i) for i in range(3)]
    given = RantzerNavVectorEnv(num_envs=3, version=version)
    got, _ = given.reset(seed=[1, 2, 3], options={"episodes": episodes[::-1]})
    np.testing.assert_array_equal(got, obs[::-1])
    assert [given.scene_at(i) for i in range(3)] == episodes[::-1]
    own = RantzerNavVectorEnv(num_envs=3, version=version)
    own.reset(seed=[1, 2, 3])
    # the rows' next episodes are their own first draws (for v0: its sampler's, drawn when needed)
    mask = np.array([True, False, True])
    given.reset(options={"reset_mask": mask, "episodes": [episodes[0], episodes[1]]})
    assert [given.scene_at(0), given.scene_at(2)] == episodes[:2]
    given.reset(options={"reset_mask": np.array([False, True, False])})
    if version == 1:
        assert given.scene_at(1) == own.scene_at(1)
    fig1 = RantzerNavVectorEnv(num_envs=2, version=version, scene=nav_scene("paper-fig1").with_start(None))
    fig1.reset(seed=0, options={"episodes": [nav_scene("paper-fig1"), nav_scene("paper-fig1").with_start((0.0, 1.0))]})
    np.testing.assert_array_equal(fig1.positions, [nav_scene("paper-fig1").start, (0.0, 1.0)])


@pytest.mark.parametrize(
    ("episodes", "match"),
    [
        ([None, None], "must be a list of 3 scenes"),
        ([nav_scene("gap-trap")] * 3, r"options\['episodes'\]\[0\]: must be a scene of random_scenes"),
        (["paper-fig1"] * 3, r"must be a NavScene with a start"),
    ],
)
def test_given_episodes_are_checked(episodes: list, match: str) -> None:
    for version in (0, 1):
        env = RantzerNavVectorEnv(num_envs=3, version=version)
        with pytest.raises(ValueError, match=match):
            env.reset(seed=0, options={"episodes": episodes})
