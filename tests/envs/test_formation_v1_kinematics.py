"""formation_v1 with unicycles and differential drives: the PettingZoo API, the exact motion of seeded rollouts
against the closed form, batched equals single, the robot-frame observation, contacts and bad input."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from rantzer_envs import formation_v1
from rantzer_envs.core.kinematics import unicycle_motion
from rantzer_envs.envs.formation.v1.compiled import compiled_kernels
from rantzer_envs.envs.formation.v1.engine import FormationBatch
from rantzer_envs.envs.nav.heading import held_time, unicycle_advance_geometry, unicycle_hold_geometry
from rantzer_envs.world.contact import Discs, geometry

#: A wide empty arena: robot 0 at the origin, the others far away (no coupling through contacts or sensing).
OPEN = {"arena": [[-20.0, -20.0], [20.0, 20.0]], "obstacles": []}
FAR = np.array([[0.0, 0.0], [15.0, 15.0], [-15.0, 15.0], [15.0, -15.0]])
MODES = ("unicycle", "diff_drive")


def _open_env(**kwargs: Any) -> Any:
    kw: dict[str, Any] = {"scene": OPEN, "v_max": 1.0, "dt": 0.1, "max_cycles": 1000} | kwargs
    return formation_v1.parallel_env(formation="square", **kw)


def _drive(env: Any, action0: Any) -> dict[str, Any]:
    """One step: robot 0 applies ``action0``, the others stand still (zero command)."""
    acts = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
    acts[env.agents[0]] = np.asarray(action0, dtype=np.float32)
    return env.step(acts)[4]


@pytest.mark.parametrize("kinematics", MODES)
@pytest.mark.parametrize("kwargs", [{}, {"task": "goal", "obstacles": 8}, {"forward_only": True, "accel_max": 2.0}])
def test_parallel_api(kinematics: str, kwargs: dict[str, Any]) -> None:
    parallel_api_test(formation_v1.parallel_env(kinematics=kinematics, **kwargs), num_cycles=150)


@pytest.mark.parametrize("kinematics", MODES)
def test_random_rollout_stays_in_space_and_never_overlaps(kinematics: str) -> None:
    kw: dict[str, Any] = {"task": "goal", "obstacles": 30, "dt": 0.05, "omega_max": 3.0}
    env = formation_v1.parallel_env(formation="hexagon", kinematics=kinematics, **kw)
    rng = np.random.default_rng(0)
    obs, infos = env.reset(seed=4)
    eng = env.engine
    r_a = env.config.spec.robot_radius
    hits = 0
    for _ in range(300):
        acts = {a: np.array([1.0, rng.uniform(-0.5, 0.5)], dtype=np.float32) for a in env.agents}  # ahead
        obs, _, term, trunc, infos = env.step(acts)
        for a in obs:
            assert env.observation_space(a).contains(obs[a])
            assert -np.pi <= infos[a]["heading"] < np.pi
        q = env.q
        np.testing.assert_array_equal([infos[a]["heading"] for a in env.possible_agents], env.headings)
        d = np.linalg.norm(q[:, None] - q[None], axis=-1) + np.eye(len(q)) * 1e9
        assert d.min() > 2 * r_a  # never ends a step overlapping another robot
        ob = eng.obstacles[0]
        gap = np.linalg.norm(q[:, None] - ob[None, :, :2], axis=-1) - ob[None, :, 2] - r_a
        assert gap.min() > 0.0  # never inside an obstacle
        (x0, y0), (x1, y1) = env.config.arena
        assert np.all(q - r_a > [x0, y0]) and np.all(q + r_a < [x1, y1])
        hits += sum(infos[a]["agent_collided"] for a in infos)
        if any(term.values()) or any(trunc.values()):
            obs, infos = env.reset()
    assert hits > 0  # the rollout did touch things


def test_a_straight_line_and_a_circle_equal_the_closed_form() -> None:
    env = _open_env(kinematics="unicycle", omega_max=2.0)
    env.reset(seed=5, options={"start": FAR, "heading": [0.3, 1.0, 2.0, 3.0]})
    theta0, others = env.headings[0], env.headings[1:]
    np.testing.assert_allclose(env.headings, [0.3, 1.0, 2.0, 3.0], rtol=0, atol=1e-15)
    for k in range(1, 31):  # v = 0.75, omega = 0 (exact in float32)
        info = _drive(env, [0.75, 0.0])
        expect = 0.75 * 0.1 * k * np.array([np.cos(theta0), np.sin(theta0)])
        np.testing.assert_allclose(env.q[0], expect, rtol=0, atol=1e-12)
        assert env.headings[0] == theta0 and info["robot_0"]["heading"] == theta0
        np.testing.assert_array_equal(env.q[1:], FAR[1:])
    q0, theta1 = env.q[0].copy(), env.headings[0]
    v, omega = 0.5, 0.5 * 2.0  # actions in units of (v_max, omega_max)
    radius = v / omega
    centre = q0 + radius * np.array([-np.sin(theta1), np.cos(theta1)])
    for k in range(1, 101):
        info = _drive(env, [0.5, 0.5])
        ang = theta1 + omega * 0.1 * k
        np.testing.assert_allclose(env.q[0], centre + radius * np.array([np.sin(ang), -np.cos(ang)]), atol=1e-12)
        assert abs(np.angle(np.exp(1j * (env.headings[0] - ang)))) < 1e-12
        assert not info["robot_0"]["agent_collided"]
    np.testing.assert_array_equal(env.headings[1:], others)


def test_diff_drive_is_the_unicycle_of_its_wheels() -> None:
    b = 0.25
    dd = _open_env(kinematics="diff_drive", wheel_base=b)
    uni = _open_env(kinematics="unicycle", omega_max=4.0)
    assert _open_env(kinematics="diff_drive").config.wheel_base == 2 * dd.config.spec.robot_radius
    dd.reset(seed=1, options={"start": FAR})
    uni.reset(seed=1, options={"start": FAR})
    np.testing.assert_array_equal(dd.headings, uni.headings)
    v, omega = (0.25 + 0.75) / 2, (0.75 - 0.25) / b
    for _ in range(50):
        _drive(dd, [0.25, 0.75])
        _drive(uni, [v, omega / 4.0])
        np.testing.assert_allclose(dd.q, uni.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(dd.headings, uni.headings, rtol=0, atol=1e-12)


def test_forward_only_and_the_acceleration_limits() -> None:
    env = _open_env(kinematics="unicycle", forward_only=True)
    env.reset(seed=0, options={"start": FAR, "heading": np.zeros(4)})
    _drive(env, [-1.0, 0.0])  # backwards is clipped to v = 0
    np.testing.assert_array_equal(env.q, FAR)
    env = _open_env(kinematics="unicycle", accel_max=2.0, alpha_max=1.0, omega_max=3.0)
    env.reset(seed=0, options={"start": FAR, "heading": np.zeros(4)})
    x, y, theta = 0.0, 0.0, 0.0
    for k in range(1, 8):  # from rest: v and omega ramp by accel_max dt and alpha_max dt per step
        _drive(env, [1.0, 1.0])
        v, omega = min(1.0, 0.2 * k), min(3.0, 0.1 * k)
        x, y, theta = unicycle_motion(np.array([x, y, theta]), v, omega, 0.1)
        np.testing.assert_allclose(env.q[0], [x, y], rtol=0, atol=1e-12)
        np.testing.assert_allclose(env.headings[0], theta, rtol=0, atol=1e-12)
    env.reset(seed=0, options={"start": FAR, "heading": np.zeros(4)})  # the last command is zero again
    _drive(env, [1.0, 0.0])
    np.testing.assert_allclose(env.q[0], [0.2 * 0.1, 0.0], rtol=0, atol=1e-15)


def test_the_seed_draws_the_holonomic_episode_then_the_headings() -> None:
    kw: dict[str, Any] = {"formation": "hexagon", "task": "goal", "obstacles": 10}
    holo = formation_v1.parallel_env(**kw)
    for kinematics in MODES:
        uni = formation_v1.parallel_env(kinematics=kinematics, **kw)
        for seed in (0, 7):
            holo.reset(seed=seed)
            infos = uni.reset(seed=seed)[1]
            np.testing.assert_array_equal(uni.q, holo.q)
            np.testing.assert_array_equal(uni.engine.obstacles, holo.engine.obstacles)
            np.testing.assert_array_equal(uni.engine.goals, holo.engine.goals)
            theta = uni.headings
            assert np.all((-np.pi <= theta) & (theta < np.pi)) and len(set(theta.tolist())) == len(theta)
            assert [infos[a]["heading"] for a in uni.agents] == theta.tolist()
            np.testing.assert_array_equal(uni.state()[: holo.state().size], holo.state())
            np.testing.assert_array_equal(uni.state()[holo.state().size :], theta.astype(np.float32))


def _rotate(vec: np.ndarray, theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * vec[..., 0] + s * vec[..., 1], c * vec[..., 1] - s * vec[..., 0]], axis=-1)


@pytest.mark.parametrize("goal_flag", [False, True])
def test_the_robot_frame_observation_is_the_world_frame_one_rotated(goal_flag: bool) -> None:
    kw: dict[str, Any] = {"formation": "hexagon", "task": "goal", "obstacles": 30, "goal_flag": goal_flag, "dt": 0.05}
    uni = formation_v1.parallel_env(kinematics="unicycle", omega_max=3.0, **kw)
    holo = formation_v1.parallel_env(**kw)
    lay = uni.layout
    rng = np.random.default_rng(1)
    obs, _ = uni.reset(seed=3)
    checked = 0
    for step in range(200):
        if step % 10 == 0:  # the holonomic robots at the same positions see the world frame
            world, _ = holo.reset(seed=3, options={"start": uni.q})
            np.testing.assert_array_equal(holo.engine.obstacles, uni.engine.obstacles)
            for i, a in enumerate(uni.agents):
                f, g = lay.decode(obs[a]), lay.decode(world[a])
                theta = uni.headings[i]
                for name in ("errors", "robots", "obstacles", "walls", "goal"):
                    np.testing.assert_allclose(f[name], _rotate(g[name], theta), rtol=0, atol=1e-5, err_msg=name)
                for name in ("neighbour_valid", "robots_valid", "obstacle_radius", "obstacles_valid", "walls_valid"):
                    np.testing.assert_array_equal(f[name], g[name], err_msg=name)
                checked += int(g["obstacles_valid"].sum() + g["robots_valid"].sum())
        obs, _, term, trunc, _ = uni.step({a: rng.uniform([0, -1], [1, 1]).astype(np.float32) for a in uni.agents})
        if any(term.values()) or any(trunc.values()):
            break
    assert checked > 0


@pytest.mark.parametrize("kinematics", MODES)
@pytest.mark.parametrize("kernels", ["numpy", "auto"])
def test_batched_equals_single(kinematics: str, kernels: str) -> None:
    kw: dict[str, Any] = {"formation": "square", "task": "goal", "obstacles": 30, "kinematics": kinematics, "dt": 0.05}
    kw |= {"accel_max": 5.0} if kinematics == "unicycle" else {"forward_only": True}
    b, steps = 3, 150
    batch = FormationBatch(b, kernels=kernels, autoreset=False, **kw)
    obs_b, info_b = batch.reset(seed=10)
    rng = np.random.default_rng(2)
    actions = rng.uniform(-1, 1, (steps, b, 4, 2))
    actions[..., 0] = np.abs(actions[..., 0])  # mostly ahead, so that the robots meet things
    singles = [formation_v1.parallel_env(**kw) for _ in range(b)]
    trace = []
    for k, env in enumerate(singles):
        obs, infos = env.reset(seed=10 + k)
        np.testing.assert_array_equal(np.stack(list(obs.values())), obs_b[k])
        np.testing.assert_array_equal([infos[a]["heading"] for a in env.agents], info_b["heading"][k])
        rows = []
        for t in range(steps):
            obs, rew, term, trunc, infos = env.step(dict(zip(env.agents, actions[t, k].astype(np.float32))))
            rows.append((env.q, env.headings, np.stack(list(obs.values())), np.array(list(rew.values()))))
            rows[-1] += ([infos[a]["agent_collided"] for a in env.possible_agents], term["robot_0"])
            if term["robot_0"] or trunc["robot_0"]:
                break
        trace.append(rows)
    hit = False
    for t in range(steps):
        obs, rew, term, trunc, infos = batch.step(actions[t].astype(np.float32))
        for k in range(b):
            if t >= len(trace[k]):
                continue
            q, theta, o, r, flags, done = trace[k][t]
            np.testing.assert_allclose(batch.positions[k], q, rtol=0, atol=1e-12)
            np.testing.assert_allclose(batch.headings[k], theta, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(infos["heading"][k], batch.headings[k])
            np.testing.assert_allclose(obs[k], o, rtol=0, atol=1e-6)
            np.testing.assert_allclose(rew[k], r, rtol=0, atol=1e-6)
            np.testing.assert_array_equal(infos["collision"][k], flags)
            assert bool(term[k]) == done
            hit |= any(flags)
    assert hit


@pytest.mark.skipif(compiled_kernels() is None, reason="numba is not installed")
def test_numba_kernels_route_unicycles_to_numpy_with_the_same_results() -> None:
    kw: dict[str, Any] = {"formation": "square", "obstacles": 8, "kinematics": "unicycle", "dt": 0.05}
    fast = FormationBatch(4, kernels="numba", **kw)
    ref = FormationBatch(4, kernels="numpy", **kw)
    assert not fast._compiled_step_applies()
    np.testing.assert_array_equal(fast.reset(seed=0)[0], ref.reset(seed=0)[0])
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-1, 1, (4, 4, 2)).astype(np.float32)
        for x, y in zip(fast.step(a)[:4], ref.step(a)[:4]):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(fast.headings, ref.headings)


def test_the_hold_time_is_the_advance_of_the_navigation_env() -> None:
    """The formation's entry point (the times held, then the formation's own shortening) equals the navigation
    env's advance when nothing shortens the arcs further."""
    rng = np.random.default_rng(3)
    rows = 200
    state = np.column_stack([rng.uniform(-2, 2, (rows, 2)), rng.uniform(-np.pi, np.pi, rows)])
    v, omega = rng.uniform(-1.5, 1.5, rows), rng.uniform(-5, 5, rows)
    centers = rng.uniform(-3, 3, (6, 2))
    radius = np.full(6, 0.4)
    keep = np.all(np.linalg.norm(state[:, None, :2] - centers[None], axis=-1) > 0.45, axis=1)
    state, v, omega = state[keep], v[keep], omega[keep]
    n = state.shape[0]
    discs = Discs(*(np.repeat(x[:, None], n, axis=1) for x in (centers[:, 0], centers[:, 1], radius, radius**2)))
    geo = geometry(state[:, :2], discs)
    lo, hi = np.full((n, 2), -2.5), np.full((n, 2), 2.5)
    new, collided = unicycle_advance_geometry(state, v, omega, 0.5, geo, discs, lo, hi, 1e-9)
    held, hit = unicycle_hold_geometry(state, v, omega, 0.5, geo, discs, lo, hi, 1e-9)
    np.testing.assert_array_equal(hit, collided)
    moved = unicycle_motion(state, v, omega, held)
    np.testing.assert_array_equal(moved[:, :2], new[:, :2])
    assert collided.any() and not collided.all()
    t, c = held_time(np.array([2.0, 0.0, 1.0]), 0.1, np.array([0.05, 0.02, 0.1]))
    np.testing.assert_array_equal(c, [True, True, False])
    assert t[1] == 0.02 and t[2] == 0.1 and t[0] < 0.05


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"kinematics": "bicycle"}, "kinematics"),
        ({"kinematics": ["unicycle"]}, "kinematics"),
        ({"kinematics": "unicycle", "omega_max": 0.0}, "omega_max"),
        ({"kinematics": "unicycle", "omega_max": -1.0}, "omega_max"),
        ({"kinematics": "unicycle", "omega_max": float("nan")}, "omega_max"),
        ({"kinematics": "diff_drive", "wheel_base": 0.0}, "wheel_base"),
        ({"kinematics": "diff_drive", "wheel_base": "wide"}, "wheel_base"),
        ({"kinematics": "unicycle", "accel_max": 0.0}, "accel_max"),
        ({"kinematics": "unicycle", "alpha_max": -2.0}, "alpha_max"),
        ({"kinematics": "unicycle", "forward_only": "yes"}, "forward_only"),
        ({"kinematics": "unicycle", "observation": "lidar"}, "kinematics"),
        ({"omega_max": 0.0}, "omega_max"),
    ],
)
def test_bad_kinematics_name_the_field(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        formation_v1.parallel_env(**kwargs)


def test_bad_heading_options() -> None:
    env = formation_v1.parallel_env(kinematics="unicycle")
    with pytest.raises(ValueError, match="heading"):
        env.reset(seed=0, options={"heading": [0.0, 1.0]})
    with pytest.raises(ValueError, match="heading"):
        env.reset(seed=0, options={"heading": [0.0, 1.0, np.nan, 0.0]})
    env.reset(seed=0, options={"heading": [0.0, 1.0, 4.0, -4.0]})
    np.testing.assert_allclose(env.headings, [0.0, 1.0, 4.0 - 2 * np.pi, 2 * np.pi - 4.0])
    with pytest.raises(ValueError, match="heading"):
        formation_v1.parallel_env().reset(seed=0, options={"heading": [0.0] * 4})


def test_holonomic_is_the_default_and_has_no_heading() -> None:
    env = formation_v1.parallel_env(formation="square", obstacles=4)
    assert env.config.kinematics == "holonomic" and env.config.robot_kinematics is None
    _, infos = env.reset(seed=0)
    assert "heading" not in infos["robot_0"]
    assert env.state_space.shape == (4 * 4 + 3 * 4,)
    np.testing.assert_array_equal(env.headings, np.zeros(4))


def test_two_robots_driving_at_each_other_stop_apart_and_both_collide() -> None:
    env = _open_env(kinematics="unicycle", omega_max=2.0)
    start = FAR.copy()
    start[1] = [1.0, 0.05]
    env.reset(seed=0, options={"start": start, "heading": [0.0, np.pi, 0.0, 0.0]})
    r_a = env.config.spec.robot_radius
    touched = np.zeros(2, dtype=bool)
    for _ in range(20):
        acts = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
        acts["robot_0"] = np.array([1.0, 0.1], dtype=np.float32)
        acts["robot_1"] = np.array([1.0, -0.1], dtype=np.float32)
        infos = env.step(acts)[4]
        q = env.q
        assert np.linalg.norm(q[0] - q[1]) > 2 * r_a
        touched |= [infos["robot_0"]["agent_collided"], infos["robot_1"]["agent_collided"]]
        assert not infos["robot_2"]["agent_collided"]
    assert touched.all()
    assert np.linalg.norm(env.q[0] - env.q[1]) < 2 * r_a + 0.05  # they did drive up to each other
