"""No rollout ever leaves the robot inside an obstacle or a wall (hypothesis: scenes, dt, v_max, actions)."""

from __future__ import annotations

import functools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene

magnitudes = st.sampled_from([1e-12, 1e-6, 0.01, 0.5, 1.0, 3.0, 1e6])
actions = st.tuples(st.floats(-math.pi, math.pi), magnitudes).map(
    lambda am: (am[1] * math.cos(am[0]), am[1] * math.sin(am[0]))
)
scenes = st.sampled_from([None, "paper-fig1", "paper-fig1-narrow", "gap-trap"])
#: Version 1 also on large worlds: the forest (2500 discs, spatially indexed) and dense random scenes.
scenes_v1 = st.sampled_from([None, "gap-trap", "forest", "dense"])
DENSE = {"num_obstacles": 60, "half_size": 8.0, "radius_range": (0.2, 0.5)}
LARGE = settings(max_examples=25, deadline=None)  # each example builds a large world


@functools.cache
def forest() -> NavScene:
    return nav_scene("forest")


def assert_free(q: np.ndarray, scene: NavScene, arena: tuple) -> None:
    """The robot disc at ``q`` is strictly outside every obstacle and inside the walls (float64 check)."""
    assert np.all(scene.betas(q) > 0.0), (q, scene.name)
    (x0, y0), (x1, y1) = arena
    rho = scene.robot_radius
    assert x0 < q[0] - rho and q[0] + rho < x1 and y0 < q[1] - rho and q[1] + rho < y1, (q, arena)


@given(
    seed=st.integers(0, 2**31 - 1),
    scene=scenes,
    dt=st.floats(1e-3, 5.0),
    v_max=st.floats(1e-2, 1e3),
    robot_radius=st.sampled_from([0.0, 0.05, 0.3]),
    plan=st.lists(actions, min_size=1, max_size=40),
)
def test_single_env_never_ends_inside(
    seed: int, scene: str | None, dt: float, v_max: float, robot_radius: float, plan: list
) -> None:
    kwargs: dict = {"dt": dt, "v_max": v_max}
    if scene is None:
        kwargs["random_scenes"] = {"robot_radius": robot_radius}
    env = RantzerNavEnv(scene=scene, **kwargs)
    env.reset(seed=seed)
    for a in plan:
        _, reward, terminated, _, info = env.step(np.array(a))
        assert env.scene is not None
        assert_free(env.position, env.scene, env.arena)
        assert math.isfinite(reward) and info["clearance"] > 0.0
        if terminated:
            env.reset()


@given(
    seed=st.integers(0, 2**31 - 1),
    dt=st.floats(1e-3, 5.0),
    v_max=st.floats(1e-2, 1e3),
    robot_radius=st.sampled_from([0.0, 0.3]),
    plan=st.lists(st.lists(actions, min_size=4, max_size=4), min_size=1, max_size=25),
)
def test_batched_env_never_ends_inside(seed: int, dt: float, v_max: float, robot_radius: float, plan: list) -> None:
    env = RantzerNavVectorEnv(num_envs=4, dt=dt, v_max=v_max, random_scenes={"robot_radius": robot_radius})
    env.reset(seed=seed)
    for step in plan:
        obs, reward, _, _, _ = env.step(np.array(step))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        for i in range(4):
            scene = env.scene_at(i)
            assert scene.arena is not None
            assert_free(env.positions[i], scene, scene.arena)


@LARGE
@given(
    seed=st.integers(0, 2**31 - 1),
    scene=scenes_v1,
    dt=st.floats(1e-3, 5.0),
    v_max=st.floats(1e-2, 1e3),
    robot_radius=st.sampled_from([0.0, 0.05, 0.3]),
    plan=st.lists(actions, min_size=1, max_size=30),
)
def test_v1_single_env_never_ends_inside(
    seed: int, scene: str | None, dt: float, v_max: float, robot_radius: float, plan: list
) -> None:
    kwargs: dict = {"dt": dt, "v_max": v_max, "version": 1}
    if scene in (None, "dense"):
        kwargs["random_scenes"] = {"robot_radius": robot_radius, **(DENSE if scene == "dense" else {})}
        scene = None
    env = RantzerNavEnv(scene=forest() if scene == "forest" else scene, **kwargs)
    env.reset(seed=seed)
    for a in plan:
        _, reward, terminated, _, info = env.step(np.array(a))
        assert env.scene is not None
        assert_free(env.position, env.scene, env.arena)
        assert math.isfinite(reward) and info["clearance"] > 0.0
        if terminated:
            env.reset()


@LARGE
@given(
    seed=st.integers(0, 2**31 - 1),
    scene=st.sampled_from(["forest", "dense"]),
    dt=st.floats(1e-3, 5.0),
    v_max=st.floats(1e-2, 1e3),
    plan=st.lists(st.lists(actions, min_size=4, max_size=4), min_size=1, max_size=20),
)
def test_v1_batched_env_never_ends_inside_on_large_worlds(
    seed: int, scene: str, dt: float, v_max: float, plan: list
) -> None:
    kwargs: dict = {"dt": dt, "v_max": v_max, "version": 1}
    if scene == "dense":
        kwargs["random_scenes"] = {"robot_radius": 0.1, **DENSE}
    else:
        kwargs["scene"] = forest()
    env = RantzerNavVectorEnv(num_envs=4, **kwargs)
    env.reset(seed=seed)
    for step in plan:
        obs, reward, _, _, _ = env.step(np.array(step))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        for i in range(4):
            s = env.scene_at(i)
            assert s.arena is not None
            assert_free(env.positions[i], s, s.arena)


def test_grazing_and_tangent_motions_never_end_inside() -> None:
    """Motions aimed tangent to an obstacle's contact circle, passing just inside and just outside it."""
    rng = np.random.default_rng(0)
    for robot_radius in (0.0, 0.2):
        env = RantzerNavEnv(dt=1.0, v_max=20.0, random_scenes={"robot_radius": robot_radius})
        for _ in range(60):
            env.reset(seed=int(rng.integers(1 << 30)))
            scene = env.scene
            assert scene is not None
            k = int(rng.integers(len(scene.obstacles)))
            c = scene.centers[k]
            big = scene.inflated_radii[k]
            q = env.position
            rel = c - q
            dist = float(np.linalg.norm(rel))
            # The tangent from q to the contact circle, offset by a few ulps to either side.
            half = math.asin(min(1.0, big / dist)) * (1.0 + float(rng.choice([-1e-12, 0.0, 1e-12])))
            base = math.atan2(rel[1], rel[0]) + float(rng.choice([-1.0, 1.0])) * half
            _, _, _, _, info = env.step(np.array([math.cos(base), math.sin(base)]))
            assert_free(env.position, scene, env.arena)
            assert info["clearance"] > 0.0
