"""RantzerNav-v1: local sensing (K nearest in range, any M), walls in the observation, one pipeline, bad input."""

from __future__ import annotations

import dataclasses
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rantzer_envs  # noqa: F401  (registers the ids)
from rantzer_envs.envs.nav.single import SCAN_LIMIT, RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.scenes import NAV_PRESETS
from rantzer_envs.scenes.model import NavScene, Obstacle
from rantzer_envs.scenes.presets import FIG1_REPULSION, nav_scene

V1 = "RantzerNav-v1"
BIG = {"random_scenes": {"num_obstacles": 2000, "half_size": 50}}
VARIANTS = [(V1, {}), ("RantzerNavFig1-v1", {})] + [(V1, {"scene": name}) for name in sorted(NAV_PRESETS)]
VARIANTS += [(V1, {"observation_mode": "lidar", "num_rays": 16}), (V1, BIG)]


def rollout(env: gym.Env, seed: int, steps: int) -> list[tuple]:
    out = []
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out.append((obs.copy(), info["distance"], info["num_sensed"]))
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        out.append((obs.copy(), reward, terminated, truncated, info["clearance"], info["num_sensed"]))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs.copy(), info["distance"]))
    return out


def same(a: list[tuple], b: list[tuple]) -> bool:
    return len(a) == len(b) and all(
        len(x) == len(y) and all(np.array_equal(u, v) for u, v in zip(x, y)) for x, y in zip(a, b)
    )


def lattice(n_side: int, seed: int = 0, robot_radius: float = 0.0) -> NavScene:
    """``n_side^2`` jittered discs on a lattice of spacing 2.2 (disjoint), goal clear in the middle."""
    rng = np.random.default_rng(seed)
    g = (np.arange(n_side) - (n_side - 1) / 2) * 2.2
    c = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + rng.uniform(-0.3, 0.3, (n_side * n_side, 2))
    r = rng.uniform(0.3, 0.5, n_side * n_side)
    half = n_side * 1.1
    goal = (1.1, 1.1) if n_side % 2 == 0 else (0.0, 0.0)
    keep = np.hypot(c[:, 0] - goal[0], c[:, 1] - goal[1]) > 2.5
    obstacles = tuple(Obstacle(center=(float(x), float(y)), radius=float(q)) for (x, y), q in zip(c[keep], r[keep]))
    arena = ((-half, -half), (half, half))
    return NavScene(goal=goal, repulsion=FIG1_REPULSION, obstacles=obstacles, robot_radius=robot_radius, arena=arena)


# -- API conformance -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(("env_id", "kwargs"), VARIANTS)
def test_checkers_pass_without_warnings(env_id: str, kwargs: dict) -> None:
    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_v1_is_registered_beside_v0_with_a_larger_observation() -> None:
    for v, size in ((0, 34), (1, 34 + 12)):
        spec = gym.spec(f"RantzerNav-v{v}")
        assert spec.kwargs["version"] == v and spec.max_episode_steps == 1000
        assert gym.spec(f"RantzerNavFig1-v{v}").kwargs == {"version": v, "scene": "paper-fig1", "dt": 0.05}
        assert gym.make(f"RantzerNav-v{v}").observation_space.shape == (size,)


@pytest.mark.parametrize("kwargs", [{}, {"observation_mode": "lidar", "num_rays": 8}, {"scene": "forest"}])
def test_seeded_rollouts_are_deterministic_and_survive_pickling(kwargs: dict) -> None:
    a = rollout(gym.make(V1, **kwargs), seed=3, steps=120)
    b = rollout(gym.make(V1, **kwargs), seed=3, steps=120)
    assert same(a, b)
    env = gym.make(V1, **kwargs).unwrapped
    env.reset(seed=5)
    for _ in range(10):
        env.step(np.array([0.4, -0.2], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(30):
        x = env.step(np.array([0.3, 0.5], dtype=np.float32))
        y = clone.step(np.array([0.3, 0.5], dtype=np.float32))
        assert np.array_equal(x[0], y[0]) and x[1:4] == y[1:4] and x[4]["num_sensed"] == y[4]["num_sensed"]


# -- local sensing -------------------------------------------------------------------------------------------
def brute_force_sensing(q: np.ndarray, scene: NavScene, s: float, k: int) -> tuple[np.ndarray, int]:
    """The K nearest obstacles whose surface is within ``s``, nearest first by surface distance."""
    surface = np.hypot(*(scene.centers - q).T) - scene.inflated_radii
    idx = np.flatnonzero(surface <= s)
    idx = idx[np.argsort(surface[idx], kind="stable")]
    rows = np.column_stack([scene.centers[idx] - q, scene.inflated_radii[idx]])[:k]
    return rows, idx.size


@pytest.mark.parametrize("scene", [None, "forest", "lattice"])
def test_table_holds_the_k_nearest_in_range_nearest_first_and_info_counts_them(scene: str | None) -> None:
    spec = lattice(30, robot_radius=0.1) if scene == "lattice" else scene
    k = 6 if scene == "forest" else 5  # the forest has points in 6 active zones
    env = RantzerNavEnv(scene=spec, version=1, max_obstacles=k, sensing_range=3.0)
    assert env.observation_space.shape == (2 + 4 * k + 12,)
    rng = np.random.default_rng(1)
    obs, info = env.reset(seed=2)
    seen_truncation = False
    for _ in range(200):
        assert env.scene is not None
        fields = env.layout.decode(obs)
        want, count = brute_force_sensing(env.position, env.scene, env.sensing_range, k)
        assert info["num_sensed"] == count
        got = np.column_stack([fields["obstacle_offset"], fields["obstacle_radius"]])[fields["obstacle_valid"]]
        np.testing.assert_allclose(got, want, atol=1e-5)
        seen_truncation |= count > k
        obs, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if terminated or truncated:
            obs, info = env.reset()
    if scene is not None:
        assert seen_truncation  # dense scenes: more than K in range, the farthest (inactive) dropped


def test_walls_in_range_are_observed_as_offsets_and_masked_otherwise() -> None:
    scene = NavScene(goal=(0.0, 0.0), repulsion=FIG1_REPULSION, arena=((-5.0, -5.0), (5.0, 5.0)), start=(4.5, -2.0))
    env = RantzerNavEnv(scene=scene, version=1, sensing_range=1.0)
    obs, _ = env.reset()
    f = env.layout.decode(obs)
    np.testing.assert_array_equal(f["wall_valid"], [False, True, False, False])
    np.testing.assert_allclose(f["wall_offset"], [[0, 0], [0.5, 0], [0, 0], [0, 0]], atol=1e-7)


def test_a_scene_with_more_obstacles_than_k_works_and_k_one_is_enough_far_apart() -> None:
    obstacles = tuple(Obstacle(center=(float(x), 3.0), radius=0.3) for x in range(-8, 9, 4))
    scene = NavScene(goal=(0.0, -3.0), repulsion=FIG1_REPULSION, obstacles=obstacles, start=(0.0, 0.0))
    env = RantzerNavEnv(scene=scene, version=1, max_obstacles=1)
    obs, info = env.reset()
    assert obs.shape == (2 + 4 + 12,) and info["num_sensed"] == 0
    with pytest.raises(ValueError, match=r"max_obstacles=8: must be >= random_scenes\.num_obstacles"):
        RantzerNavEnv(version=0, random_scenes={"num_obstacles": 9})
    RantzerNavEnv(version=1, random_scenes={"num_obstacles": 9}).reset(seed=0)


# -- bad input -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_obstacles": 0}, "max_obstacles=0"),
        ({"observation_mode": "lidar", "num_rays": 0}, "num_rays=0"),
        ({"version": 2}, "version=2"),
        ({"version": True}, "version=True"),
    ],
)
def test_bad_kwargs_name_the_field(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make(V1, **kwargs)


def test_active_zones_needing_more_than_k_slots_are_rejected() -> None:
    # four discs around a point, their zones (radius sqrt(1 + 0.09)) all contain (0, 0)
    obstacles = tuple(Obstacle(center=c, radius=0.3) for c in [(0.8, 0.0), (-0.8, 0.0), (0.0, 0.8), (0.0, -0.8)])
    scene = NavScene(goal=(4.0, 4.0), repulsion=FIG1_REPULSION, obstacles=obstacles, arena=((-6, -6), (6, 6)))
    with pytest.raises(ValueError, match=r"max_obstacles=3: 4 active repulsion zones .* overlap at"):
        RantzerNavEnv(scene=scene, version=1, max_obstacles=3)
    RantzerNavEnv(scene=scene, version=1, max_obstacles=4).reset(seed=0)


def test_an_arena_that_does_not_contain_the_goal_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"goal=\[9.0, 0.0\]: outside arena"):
        NavScene(goal=(9.0, 0.0), repulsion=FIG1_REPULSION, arena=((-5.0, -5.0), (5.0, 5.0)))


# -- one pipeline, two collision backends --------------------------------------------------------------------
def assert_batched_equals_sync(
    kwargs: dict, num_envs: int, steps: int, seed: int, scale: float = 1.2, kernels: str = "auto"
) -> None:
    venv = gym.make_vec(V1, num_envs=num_envs, vectorization_mode="vector_entry_point", kernels=kernels, **kwargs)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(V1, **kwargs) for _ in range(num_envs)])
    o1, i1 = venv.reset(seed=seed)
    o2, i2 = sync.reset(seed=seed)
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(i1["num_sensed"], i2["num_sensed"])
    rng = np.random.default_rng(seed)
    layout = venv.unwrapped.layout
    collisions = 0
    for t in range(steps):
        a = rng.uniform(-scale, scale, (num_envs, 2)).astype(np.float32)
        if t % 3:  # head for the nearest obstacle (or the shortest lidar ray): contacts happen
            if layout.mode == "table":
                a = layout.decode(o1)["obstacle_offset"][:, 0].astype(np.float32) * 10.0
            else:
                angle = np.argmin(o1[:, 2:], axis=1) * 2 * np.pi / layout.num_rays
                a = np.stack([np.cos(angle), np.sin(angle)], axis=1).astype(np.float32) * scale
        r1, r2 = venv.step(a), sync.step(a)
        o1 = r1[0]
        np.testing.assert_allclose(r1[0], r2[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(r1[1], r2[1], rtol=0, atol=1e-12)
        for flags in ((r1[2], r2[2]), (r1[3], r2[3])):
            np.testing.assert_array_equal(*flags)
        for key in ("is_success", "collision", "num_sensed"):
            np.testing.assert_array_equal(r1[4][key], r2[4][key])
        for key in ("distance", "clearance"):
            np.testing.assert_allclose(r1[4][key], r2[4][key], rtol=0, atol=1e-12)
        collisions += int(r1[4]["collision"].sum())
    assert collisions > 0  # the contact rule was exercised
    venv.close()
    sync.close()


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"random_scenes": {"robot_radius": 0.2}, "max_obstacles": 3},
        {"observation_mode": "lidar", "num_rays": 12},
        {"random_scenes": {"num_obstacles": 60, "half_size": 8}, "max_obstacles": 4},
        {"scene": "gap-trap", "max_episode_steps": 40},
        {"progress_metric": "geodesic", "max_episode_steps": 50},
    ],
)
@pytest.mark.parametrize("kernels", ["numpy", "numba"])
def test_batched_equals_sync_vector_env(kwargs: dict, kernels: str) -> None:
    if kernels == "numba" and kwargs.get("observation_mode") == "lidar":
        kernels = "auto"  # the lidar mode steps on numpy
    assert_batched_equals_sync(kwargs, num_envs=4, steps=150, seed=7, kernels=kernels)


@pytest.mark.parametrize("mode", ["table", "lidar"])
def test_batched_equals_sync_on_a_shared_large_scene(mode: str) -> None:
    scene = lattice(24, robot_radius=0.05)
    assert len(scene.obstacles) > SCAN_LIMIT
    venv = RantzerNavVectorEnv(num_envs=2, scene=scene, version=1)
    venv.reset(seed=0)
    assert venv.rows._index is not None  # the shared-scene index, not per-row slots
    kwargs = {"scene": scene, "observation_mode": mode, "num_rays": 10, "max_episode_steps": 60}
    if mode == "table":
        kwargs["progress_metric"] = "geodesic"
    for kernels in ("numpy", "auto"):
        assert_batched_equals_sync(kwargs, num_envs=4, steps=120, seed=3, scale=3.0, kernels=kernels)


def test_single_env_cost_does_not_scan_a_large_scene() -> None:
    env = RantzerNavEnv(scene=lattice(40), version=1)
    env.reset(seed=0)
    assert env._index is not None
    assert len(env._candidates(*env.position.tolist())) < 40  # a cell's list, not the 1600 discs


def test_make_vec_builds_the_native_v1_env_and_reset_mask_resets_only_those_rows() -> None:
    env = gym.make_vec("rantzer_envs:RantzerNav-v1", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(env, RantzerNavVectorEnv) and env.version == 1
    assert env.single_observation_space == gym.make(V1).observation_space
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["num_sensed"].shape == (3,)
    env.step(np.full((3, 2), 0.5, dtype=np.float32))
    before = env.positions
    obs2, _ = env.reset(options={"reset_mask": np.array([False, True, False])})
    after = env.positions
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    assert not np.array_equal(after[1], before[1])
    np.testing.assert_array_equal(obs2[[0, 2]], env.step(np.zeros((3, 2), np.float32))[0][[0, 2]])


def test_batched_v1_on_a_shared_large_scene_pickles_and_continues_identically() -> None:
    env = RantzerNavVectorEnv(num_envs=3, scene=lattice(20), version=1, max_episode_steps=30)
    env.reset(seed=1)
    clone = pickle.loads(pickle.dumps(env))
    rng = np.random.default_rng(2)
    for _ in range(60):
        a = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        x, y = env.step(a), clone.step(a)
        assert np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) and np.array_equal(x[2], y[2])


@pytest.mark.parametrize("shared", [False, True])
def test_batched_rows_that_would_end_inside_stay_put_with_a_consistent_geometry(
    monkeypatch: pytest.MonkeyPatch, shared: bool
) -> None:
    """With the sweep switched off, motions end inside obstacles: those rows stay put (a collision) and the
    geometry kept for sensing and the next sweep is that of the final positions (per-row slots and the
    shared index, whose candidate lists are regathered for those rows)."""
    from rantzer_envs.envs.nav import vector_motion
    from rantzer_envs.world.contact import geometry

    scene = lattice(7) if shared else lattice(4)
    assert (len(scene.obstacles) > SCAN_LIMIT) == shared
    env = RantzerNavVectorEnv(16, scene=scene, version=1, kernels="numpy")  # the numpy internals (test_nav_fast
    env.reset(seed=0)  # checks the compiled step against them)
    assert (env.rows._index is not None) == shared
    monkeypatch.setattr(vector_motion, "sweep_geometry", lambda q, *args: np.ones(q.shape[0]))
    rng = np.random.default_rng(0)
    stayed = 0
    for _ in range(60):
        before = env.positions
        obs, _, _, _, info = env.step(rng.uniform(-1.0, 1.0, (16, 2)) * 10.0)
        after = env.positions
        hit = info["collision"]
        stayed += int(hit.sum())
        np.testing.assert_array_equal(after[hit], before[hit])
        assert np.all(info["clearance"] > 0.0)
        fresh = geometry(env.rows._q, env.rows._discs)
        for kept, want in zip(env.rows._geo, fresh):
            np.testing.assert_array_equal(kept, want)
        if shared:  # the kept candidates of every row hold the discs within reach of it
            assert env.rows._index is not None
            cx, cy, r = env.rows._index.gather_slots(env.rows._q)
            near = np.sqrt((cx - env.rows._q[:, 0]) ** 2 + (cy - env.rows._q[:, 1]) ** 2) - r <= env.sensing_range
            for b in range(16):
                kept_b = set(zip(env.rows._discs.cx[:, b].tolist(), env.rows._discs.cy[:, b].tolist()))
                assert set(zip(cx[near[:, b], b].tolist(), cy[near[:, b], b].tolist())) <= kept_b
        np.testing.assert_array_equal(env.stepper.sense(env.rows._q).obs, obs)  # sensed at the final positions
    assert stayed > 0


def test_switching_between_random_and_fixed_scenes_draws_as_single_envs() -> None:
    """Every row draws its episodes from its own generator with the one sampler, as a single env does:
    across switches (random scenes, then random starts in a fixed scene without a start, then random scenes
    again) the rows play what single envs seeded alike play."""
    scene = dataclasses.replace(nav_scene("gap-trap"), start=None)
    n = 20
    kwargs = {"max_episode_steps": 12}
    venv = gym.make_vec(V1, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(V1, **kwargs) for _ in range(n)])
    rng = np.random.default_rng(0)
    for t, options in enumerate((None, {"scene": scene}, {"scene": None})):
        o1, _ = venv.reset(seed=5 if t == 0 else None, options=options)
        o2, _ = sync.reset(seed=5 if t == 0 else None, options=options)
        np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
        for _ in range(40):
            a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
            r1, r2 = venv.step(a), sync.step(a)
            np.testing.assert_allclose(r1[0], r2[0], rtol=0, atol=1e-12)
            np.testing.assert_array_equal(r1[2], r2[2])
            np.testing.assert_array_equal(r1[3], r2[3])
