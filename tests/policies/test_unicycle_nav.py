"""The analytic baselines for robots that cannot move sideways (docs/theory.md, "Robots that cannot move
sideways"), rolled out on the exact unicycle motion from robot-frame observations."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.core.kinematics import offset_point, unicycle_motion
from rantzer_envs.core.navigation import phi
from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.policies.unicycle_nav import GradientTrackingPolicy, OffsetPointPolicy
from rantzer_envs.scenes.model import NavScene, Obstacle
from rantzer_envs.scenes.offset import offset_scene
from rantzer_envs.scenes.presets import FIG1_REPULSION

SCENE = NavScene(
    goal=(0.2, 3.0),
    start=(0.1, -3.0),
    repulsion=FIG1_REPULSION,
    obstacles=(Obstacle(center=(0.0, 0.0), radius=0.5), Obstacle(center=(1.5, 1.0), radius=0.4)),
    robot_radius=0.1,
    arena=((-4.0, -4.0), (4.0, 4.0)),
)
LAYOUT = NavObservationLayout("table", max_obstacles=2)


def robot_frame_obs(state: np.ndarray, scene: NavScene) -> np.ndarray:
    """The table observation of the robot at ``state`` in its own frame (every obstacle sensed)."""
    c, s = np.cos(state[2]), np.sin(state[2])
    rot = np.array([[c, s], [-s, c]])  # world -> robot frame
    goal = rot @ (np.asarray(scene.goal) - state[:2])
    offsets = (scene.centers - state[:2]) @ rot.T
    return LAYOUT.encode(goal[None], offsets[None], scene.inflated_radii[None], np.ones((1, 2), dtype=bool))


def _world(state: np.ndarray, u: np.ndarray) -> np.ndarray:
    c, s = np.cos(state[2]), np.sin(state[2])
    return np.array([[c, -s], [s, c]]) @ u


def test_offset_point_moves_with_u_exactly_along_a_rollout() -> None:
    offset, dt = 0.05, 0.005
    policy = OffsetPointPolicy(LAYOUT, SCENE.repulsion, 0.2, offset, v_max=1e3, omega_max=1e4)
    state = np.array([0.1, -3.0, 0.3])
    inflated = offset_scene(SCENE, offset)
    for _ in range(6000):
        obs = robot_frame_obs(state, SCENE)
        v, omega = policy.command(obs)
        u = _world(state, policy.velocity(obs)[0])
        h = 1e-6  # p' of the exact motion, by a central difference
        dp = offset_point(unicycle_motion(state, v[0], omega[0], h), offset) - offset_point(
            unicycle_motion(state, v[0], omega[0], -h), offset
        )
        np.testing.assert_allclose(dp / (2 * h), u, rtol=0, atol=1e-7 * (1 + np.linalg.norm(u)))
        state = unicycle_motion(state, v[0], omega[0], dt)
        assert np.all(inflated.betas(offset_point(state, offset)) > 0)  # p outside the inflated obstacles
        assert np.all(SCENE.betas(state[:2]) > 0)  # hence the robot outside the obstacles
        if np.linalg.norm(offset_point(state, offset) - SCENE.goal) < 1e-3:
            break
    assert np.linalg.norm(offset_point(state, offset) - SCENE.goal) < 1e-3


def test_offset_point_saturates_as_a_time_rescaling() -> None:
    policy = OffsetPointPolicy(LAYOUT, SCENE.repulsion, 0.2, 0.05, v_max=1.0, omega_max=0.6)
    obs = robot_frame_obs(np.array([0.1, -3.0, 0.3]), SCENE)
    u = policy.velocity(obs)[0]
    v, omega = policy.command(obs)
    action, _ = policy.predict(obs[0])
    assert action.shape == (2,) and np.all(np.abs(action) <= 1.0) and np.max(np.abs(action)) == pytest.approx(1.0)
    p_dot = np.array([v[0], 0.05 * omega[0]])  # robot frame: v e + l omega e_perp
    scale = p_dot @ u / (u @ u)
    assert 0.0 < scale < 1.0
    np.testing.assert_allclose(p_dot, scale * u, rtol=1e-12)


def test_gradient_tracking_never_increases_phi_and_stays_clear() -> None:
    k_a, dt = 0.2, 0.002
    policy = GradientTrackingPolicy(LAYOUT, SCENE.repulsion, k_a, v_max=2.0, omega_max=3.0, k=2.0)
    state = np.array([0.1, -3.0, 2.5])  # facing away from the goal
    args = (SCENE.goal, k_a, SCENE.centers, SCENE.inflated_radii, SCENE.repulsion)
    last = float(phi(state[:2], *args))
    for _ in range(20000):
        v, omega = policy.command(robot_frame_obs(state, SCENE))
        state = unicycle_motion(state, v[0], omega[0], dt)
        value = float(phi(state[:2], *args))
        assert value <= last + 1e-12
        last = value
    assert np.all(SCENE.betas(state[:2]) > 0)
    assert np.linalg.norm(state[:2] - SCENE.goal) < 0.05


def test_bad_offsets_name_the_field() -> None:
    with pytest.raises(ValueError, match="offset"):
        OffsetPointPolicy(LAYOUT, SCENE.repulsion, 0.2, 0.0)
    with pytest.raises(ValueError, match="offset"):
        OffsetPointPolicy.for_scene(SCENE, LAYOUT, -0.1)
    with pytest.raises(ValueError, match=r"offset=2\.5: too large"):
        offset_scene(SCENE, 2.5)  # the goal inside the repulsion zone of the inflated obstacle at (1.5, 1)
    with pytest.raises(ValueError, match="omega_max"):
        GradientTrackingPolicy(LAYOUT, SCENE.repulsion, 0.2, omega_max=0.0)


def test_for_scene_takes_the_gain_of_the_inflated_scene() -> None:
    policy = OffsetPointPolicy.for_scene(SCENE, LAYOUT, 0.05, gain="paper")
    from rantzer_envs.policies.gains import scene_gain

    assert policy.k_a == scene_gain(offset_scene(SCENE, 0.05), "paper")
    assert policy.k_a > scene_gain(SCENE, "paper")  # larger radii: a larger M m1


def test_offset_point_hold_samples_the_holonomic_euler_steps() -> None:
    offset, dt = 0.05, 0.05
    policy = OffsetPointPolicy(
        LAYOUT, SCENE.repulsion, 0.2, offset, v_max=1.0, omega_max=4.0, dt=dt, integrator="euler"
    )
    state = np.array([0.1, -3.0, 0.3])
    inflated = offset_scene(SCENE, offset)
    for _ in range(1500):
        obs = robot_frame_obs(state, SCENE)
        v, omega = policy.command(obs)
        assert abs(v[0]) <= 1.0 + 1e-12 and abs(omega[0]) <= 4.0 + 1e-12
        u = _world(state, policy.velocity(obs)[0])
        p = offset_point(state, offset)
        state = unicycle_motion(state, v[0], omega[0], dt)
        step = offset_point(state, offset) - p
        # p moves by a positive multiple (<= 1) of dt u, exactly: the holonomic Euler step, rescaled
        scale = min(1.0, step @ u / (u @ u) / dt) if u @ u > 1e-12 else 1.0
        assert scale > 0.0
        np.testing.assert_allclose(step, scale * dt * u, rtol=0, atol=1e-12)
        assert np.all(inflated.betas(offset_point(state, offset)) > 0) and np.all(SCENE.betas(state[:2]) > 0)
    assert np.linalg.norm(offset_point(state, offset) - SCENE.goal) < 0.02
