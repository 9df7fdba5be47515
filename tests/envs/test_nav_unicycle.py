"""RantzerNav-v1 with a unicycle or a differential drive (single env): the API checks, the exact motion of a
seeded rollout against the closed form, the robot-frame observation, contacts and bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rantzer_envs  # noqa: F401
from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.scenes.model import NavScene, Obstacle
from rantzer_envs.scenes.presets import FIG1_REPULSION

OPEN = NavScene(
    goal=(9.0, 9.0),
    start=(0.0, 0.0),
    repulsion=FIG1_REPULSION,
    obstacles=(Obstacle(center=(-8.0, 8.0), radius=0.5),),
    arena=((-10.0, -10.0), (10.0, 10.0)),
)


@pytest.mark.parametrize("kinematics", ["unicycle", "diff_drive"])
def test_check_env_gymnasium_and_sb3(kinematics: str) -> None:
    env = gym.make("RantzerNav-v1", kinematics=kinematics)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(RantzerNavEnv(kinematics=kinematics), warn=True)
    obs, _ = env.reset(seed=3)
    for _ in range(200):
        obs, _, term, trunc, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert -np.pi <= info["heading"] < np.pi
        if term or trunc:
            obs, _ = env.reset()


def test_a_straight_line_and_a_circle_equal_the_closed_form() -> None:
    env = RantzerNavEnv(scene=OPEN, kinematics="unicycle", v_max=1.0, omega_max=2.0, dt=0.1)
    env.reset(seed=5)
    theta0 = env.heading
    for k in range(1, 31):  # v = 0.75, omega = 0 (exact in float32)
        env.step(np.array([0.75, 0.0], dtype=np.float32))
        expect = 0.75 * 0.1 * k * np.array([np.cos(theta0), np.sin(theta0)])
        np.testing.assert_allclose(env.position, expect, rtol=0, atol=1e-12)
        assert env.heading == theta0
    q0, theta1 = env.position.copy(), env.heading
    v, omega = 0.5, 0.5 * 2.0  # actions in units of (v_max, omega_max)
    radius = v / omega
    centre = q0 + radius * np.array([-np.sin(theta1), np.cos(theta1)])
    for k in range(1, 101):
        _, _, term, _, info = env.step(np.array([0.5, 0.5], dtype=np.float32))
        ang = theta1 + omega * 0.1 * k
        np.testing.assert_allclose(env.position, centre + radius * np.array([np.sin(ang), -np.cos(ang)]), atol=1e-12)
        assert abs(np.angle(np.exp(1j * (env.heading - ang)))) < 1e-12
        assert not term and not info["collision"]


def test_diff_drive_is_the_unicycle_of_its_wheels() -> None:
    wheels = np.array([0.25, 0.75], dtype=np.float32)  # exact in float32
    b = 0.5
    dd = RantzerNavEnv(scene=OPEN, kinematics="diff_drive", wheel_base=b)
    uni = RantzerNavEnv(scene=OPEN, kinematics="unicycle", omega_max=2.0)
    dd.reset(seed=1)
    uni.reset(seed=1)
    v, omega = (0.25 + 0.75) / 2, (0.75 - 0.25) / b
    for _ in range(50):
        a, _, _, _, _ = dd.step(wheels)
        c, _, _, _, _ = uni.step(np.array([v, omega / 2.0], dtype=np.float32))
        np.testing.assert_allclose(dd.position, uni.position, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a, c)


def test_observations_are_in_the_robots_frame() -> None:
    env = RantzerNavEnv(scene=OPEN, kinematics="unicycle")
    obs, _ = env.reset(seed=2)
    for _ in range(20):
        theta, q = env.heading, env.position
        rot = np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]])
        f = env.layout.decode(obs)
        np.testing.assert_allclose(f["goal"], rot @ (np.array(OPEN.goal) - q), rtol=1e-6, atol=1e-5)
        assert np.linalg.norm(f["goal"]) == pytest.approx(np.linalg.norm(np.array(OPEN.goal) - q), rel=1e-6)
        obs, *_ = env.step(np.array([0.3, 0.7], dtype=np.float32))


def test_driving_into_an_obstacle_stops_outside_it() -> None:
    scene = NavScene(
        goal=(0.0, 5.0),
        start=(0.0, -2.0),
        repulsion=FIG1_REPULSION,
        obstacles=(Obstacle(center=(0.0, 0.0), radius=0.5),),
        robot_radius=0.1,
        arena=((-6.0, -6.0), (6.0, 6.0)),
    )
    env = RantzerNavEnv(scene=scene, kinematics="unicycle", omega_max=3.0)
    env.reset(seed=0)
    # turn to face +y (towards the obstacle), then drive on a slight arc
    while abs(np.angle(np.exp(1j * (env.heading - np.pi / 2)))) > 0.3:
        env.step(np.array([0.0, 1.0], dtype=np.float32))
    for _ in range(100):
        _, _, term, _, info = env.step(np.array([1.0, 0.02], dtype=np.float32))
        assert np.linalg.norm(env.position) >= 0.6  # never inside the inflated obstacle
        if term:
            break
    assert info["collision"] and np.linalg.norm(env.position) < 0.6 + 1e-3


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"kinematics": "bicycle"}, "kinematics"),
        ({"kinematics": "unicycle", "omega_max": 0.0}, "omega_max"),
        ({"kinematics": "diff_drive", "wheel_base": 0.0}, "wheel_base"),
        ({"kinematics": "unicycle", "observation_mode": "lidar"}, "kinematics"),
    ],
)
def test_bad_kinematics_name_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        gym.make("RantzerNav-v1", **kwargs)


def test_the_default_robot_is_holonomic_and_unchanged() -> None:
    env = RantzerNavEnv(scene=OPEN)
    _, info = env.reset(seed=0)
    assert env.heading == 0.0 and "heading" not in info
    env.step(np.array([1.0, 0.0], dtype=np.float32))
    np.testing.assert_allclose(env.position, [0.1, 0.0], atol=1e-15)
