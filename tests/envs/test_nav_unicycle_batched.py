"""The batched RantzerNav-v1 with a unicycle or a differential drive: each row plays what a single env seeded
alike plays (flags exact, values to 1e-12), the compiled step gives the numpy step's results bit for bit, and
the API holds (spaces, infos, the SB3 VecEnv of PPO's training)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.scenes.model import NavScene, Obstacle
from rantzer_envs.scenes.presets import FIG1_REPULSION

ROBOTS: list[dict[str, Any]] = [
    {"kinematics": "unicycle"},
    {"kinematics": "diff_drive", "wheel_base": 0.4},
    {"kinematics": "unicycle", "forward_only": True, "accel_max": 3.0, "alpha_max": 5.0, "omega_max": 2.0},
    {"kinematics": "unicycle", "omega_max": 20.0},  # steps turning by more than pi / 2: swept in pieces
]
#: Obstacles in the way, a fixed scene with random starts (no start).
FIELD = NavScene(
    goal=(4.0, 0.0),
    repulsion=FIG1_REPULSION,
    obstacles=tuple(Obstacle(center=(x, y), radius=0.45) for x in (-2.0, 0.0, 2.0) for y in (-2.0, 0.0, 2.0)),
    arena=((-5.0, -5.0), (5.0, 5.0)),
)
STEPS = 60


def actions(rng: np.random.Generator, obs: np.ndarray) -> np.ndarray:
    """Random commands, full speed ahead half of the time (into obstacles and walls: contacts), beyond the box."""
    a = rng.uniform(-1.3, 1.3, (obs.shape[0], 2))
    ahead = rng.uniform(size=obs.shape[0]) < 0.5
    a[ahead, 0] = 1.0
    return a.astype(np.float32)


def rollout_pair(robot: dict[str, Any], scene: NavScene | None, rows: int, steps: int, seed: int) -> int:
    """Step the batched env and ``rows`` single envs with the same actions; assert they agree; return the
    number of episodes that ended (the comparison must cross auto-resets)."""
    vec = RantzerNavVectorEnv(rows, scene=scene, max_episode_steps=STEPS, kernels="numpy", **robot)
    singles = [RantzerNavEnv(scene=scene, **robot) for _ in range(rows)]
    obs, info = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=seed + i)
        np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-12)
        assert info["heading"][i] == pytest.approx(inf["heading"], abs=1e-12)
    rng = np.random.default_rng(seed)
    ended = np.zeros(rows, dtype=bool)
    count = np.zeros(rows, dtype=np.int64)
    episodes = 0
    for _ in range(steps):
        a = actions(rng, obs)
        obs, reward, term, trunc, info = vec.step(a)
        for i, env in enumerate(singles):
            if ended[i]:  # the batched row auto-resets on this step (NEXT_STEP): the single env resets
                o, inf = env.reset()
                assert not (term[i] or trunc[i]) and reward[i] == 0.0
                ended[i] = False
                count[i] = 0
            else:
                o, r, te, tr, inf = env.step(a[i])
                count[i] += 1
                tr = tr or count[i] >= STEPS
                assert (te, tr) == (bool(term[i]), bool(trunc[i]))
                assert inf["collision"] == info["collision"][i] and inf["is_success"] == info["is_success"][i]
                assert r == pytest.approx(reward[i], abs=1e-12)
                ended[i] = te or tr
                episodes += int(te or tr)
            np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-12)
            np.testing.assert_allclose(vec.positions[i], env.position, rtol=0, atol=1e-12)
            assert info["heading"][i] == pytest.approx(env.heading, abs=1e-12)
            assert -np.pi <= info["heading"][i] < np.pi
    return episodes


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: "-".join(f"{k}={v}" for k, v in r.items()))
def test_batched_rows_equal_single_envs_on_random_scenes(robot: dict[str, Any]) -> None:
    assert rollout_pair(robot, None, rows=5, steps=150, seed=11) >= 5


@pytest.mark.parametrize("robot", ROBOTS[:2], ids=["unicycle", "diff_drive"])
def test_batched_rows_equal_single_envs_in_a_fixed_scene(robot: dict[str, Any]) -> None:
    assert rollout_pair(robot, FIELD, rows=4, steps=150, seed=3) >= 4


def test_given_episodes_draw_the_heading_as_a_single_env_given_the_scene() -> None:
    vec = RantzerNavVectorEnv(3, scene=FIELD, kinematics="unicycle", kernels="numpy")
    scenes = [FIELD.with_start((-4.0, -4.0 + i)) for i in range(3)]
    obs, info = vec.reset(seed=[7, 8, 9], options={"episodes": scenes})
    for i, scene in enumerate(scenes):
        env = RantzerNavEnv(kinematics="unicycle")
        o, inf = env.reset(seed=7 + i, options={"scene": scene})
        assert info["heading"][i] == inf["heading"]
        np.testing.assert_array_equal(obs[i], o)


def compiled_pair(robot: dict[str, Any], scene: NavScene | None) -> tuple[RantzerNavVectorEnv, RantzerNavVectorEnv]:
    fast = RantzerNavVectorEnv(16, scene=scene, max_episode_steps=STEPS, kernels="numba", **robot)
    slow = RantzerNavVectorEnv(16, scene=scene, max_episode_steps=STEPS, kernels="numpy", **robot)
    assert (fast.kernels, slow.kernels) == ("numba", "numpy")
    return fast, slow


def assert_equal_results(a: Any, b: Any) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_equal_results(a[key], b[key])
    elif isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b)
        for x, y in zip(a, b):
            assert_equal_results(x, y)
    else:
        x, y = np.asarray(a), np.asarray(b)
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: "-".join(f"{k}={v}" for k, v in r.items()))
@pytest.mark.parametrize("scene", [None, FIELD], ids=["random", "fixed"])
def test_compiled_step_equals_numpy_step(robot: dict[str, Any], scene: NavScene | None) -> None:
    fast, slow = compiled_pair(robot, scene)
    assert_equal_results(fast.reset(seed=5), slow.reset(seed=5))
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(200):
        a = actions(rng, np.zeros((16, 1)))
        out_fast, out_slow = fast.step(a), slow.step(a)
        for x, y in zip(out_fast, out_slow):
            assert_equal_results(x, y)
        np.testing.assert_array_equal(fast.headings, slow.headings)
        ended += int(np.sum(out_fast[2] | out_fast[3]))
    assert ended >= 16


@pytest.mark.parametrize("robot", [ROBOTS[0], ROBOTS[3]], ids=["unicycle", "fast_turn"])
def test_compiled_step_equals_numpy_step_over_a_long_rollout(robot: dict[str, Any]) -> None:
    """The compiled arc (with the headings' cosines and sines carried by angle addition) is the numpy one's
    twin over long episodes: flags exact, values to 1e-12, and the carried cosines and sines stay the
    headings'."""
    fast = RantzerNavVectorEnv(16, scene=FIELD, max_episode_steps=1000, kernels="numba", **robot)
    slow = RantzerNavVectorEnv(16, scene=FIELD, max_episode_steps=1000, kernels="numpy", **robot)
    assert (fast.kernels, slow.kernels) == ("numba", "numpy")
    fast.reset(seed=2)
    slow.reset(seed=2)
    rng = np.random.default_rng(4)
    for _ in range(1500):
        a = rng.uniform(-1.0, 1.0, (16, 2)).astype(np.float32)
        a[:, 0] = np.abs(a[:, 0]) * 0.3  # slowly, turning: long episodes, contacts now and then
        (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) = fast.step(a), slow.step(a)
        for x, y in ((te1, te2), (tr1, tr2), (i1["collision"], i2["collision"])):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.positions, slow.positions, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.headings, slow.headings, rtol=0, atol=1e-12)
    for env in (fast, slow):
        trig = env.rows._trig[:, :16]
        held = trig[0] == env.headings  # the rows whose cosine and sine are cached for their heading
        assert held.sum() >= 8
        np.testing.assert_allclose(trig[1, held], np.cos(env.headings[held]), rtol=0, atol=1e-12)
        np.testing.assert_allclose(trig[2, held], np.sin(env.headings[held]), rtol=0, atol=1e-12)


def test_a_bad_action_changes_nothing() -> None:
    for kernels in ("numba", "numpy"):
        env = RantzerNavVectorEnv(2, kinematics="unicycle", accel_max=1.0, kernels=kernels)
        env.reset(seed=0)
        env.step(np.array([[1.0, 1.0], [1.0, -1.0]], dtype=np.float32))
        before = (env.positions, env.headings, env.rows._command.copy())
        with pytest.raises(ValueError, match="actions: rows \\[1\\] are not finite"):
            env.step(np.array([[1.0, 0.0], [np.nan, 0.0]], dtype=np.float32))
        for x, y in zip(before, (env.positions, env.headings, env.rows._command)):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("kinematics", ["unicycle", "diff_drive"])
def test_spaces_infos_and_the_sb3_vec_env(kinematics: str) -> None:
    from stable_baselines3.common.vec_env import VecCheckNan

    from rantzer_envs.sb3.make import make_vec_env

    env = RantzerNavVectorEnv(8, kinematics=kinematics)
    single = RantzerNavEnv(kinematics=kinematics)
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["_heading"].all()
    for _ in range(100):
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    venv = VecCheckNan(make_vec_env("RantzerNav-v1", 4, 0, env_kwargs={"kinematics": kinematics}, vec_env="native"))
    venv.reset()
    for _ in range(50):
        venv.step(np.stack([venv.action_space.sample() for _ in range(4)]))
    venv.close()
