"""The unicycle step and the robot-frame observation of RantzerNav (:mod:`rantzer_envs.envs.nav.heading`)."""

from __future__ import annotations

import numpy as np

from rantzer_envs.core.kinematics import unicycle_motion
from rantzer_envs.envs.nav.heading import to_robot_frame, unicycle_advance
from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.world.pymunk_world import CONTACT_SKIN

LO, HI = np.array([-5.0, -5.0]), np.array([5.0, 5.0])


def test_free_rows_follow_the_arc_and_colliding_rows_stop_short() -> None:
    states = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [4.9, 0.0, 0.0]])
    v, omega = np.array([1.0, 1.0, 1.0]), np.array([0.5, 0.0, 0.0])
    centers, rho = np.array([[0.0, 3.0]]), np.array([0.5])
    new, hit = unicycle_advance(states, v, omega, 1.0, centers, rho, LO, HI)
    np.testing.assert_array_equal(hit, [False, False, True])
    np.testing.assert_allclose(new[0], unicycle_motion(states[0], 1.0, 0.5, 1.0), atol=1e-15)
    np.testing.assert_allclose(new[2, :2], [5.0 - CONTACT_SKIN, 0.0], atol=1e-12)  # the wall at x = 5


def test_robot_frame_rotates_offsets_only() -> None:
    layout = NavObservationLayout("table", max_obstacles=2, walls=True)
    goal = np.array([[1.0, 0.0]])
    offsets = np.array([[[0.0, 2.0], [0.0, 0.0]]])
    obs = layout.encode(
        goal,
        offsets,
        np.array([[0.3, 0.0]]),
        np.array([[True, False]]),
        np.array([[[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]]]),
        np.ones((1, 4), bool),
    )
    to_robot_frame(obs, layout, np.array([np.pi / 2]))  # facing +y
    f = layout.decode(obs)
    np.testing.assert_allclose(f["goal"][0], [0.0, -1.0], atol=1e-7)  # the goal on the robot's right
    np.testing.assert_allclose(f["obstacle_offset"][0, 0], [2.0, 0.0], atol=1e-7)  # the obstacle ahead
    assert f["obstacle_radius"][0, 0] == np.float32(0.3) and f["obstacle_valid"].tolist() == [[True, False]]
    np.testing.assert_allclose(f["wall_offset"][0, 3], [1.0, 0.0], atol=1e-7)  # the y_max wall ahead


def test_the_row_rotation_equals_the_batched_one() -> None:
    from rantzer_envs.envs.nav.heading import frame_pairs, to_robot_frame_xy

    layout = NavObservationLayout("table", max_obstacles=3, walls=True)
    rng = np.random.default_rng(4)
    obs = rng.normal(size=(20, layout.size)).astype(np.float32)
    theta = rng.uniform(-np.pi, np.pi, 20)
    rows = obs.copy()
    to_robot_frame(obs, layout, theta)
    pairs = frame_pairs(layout)
    for i in range(20):
        buf = rows[i].astype(np.float64).tolist()
        to_robot_frame_xy(buf, pairs[:, 0].tolist(), float(theta[i]))
        rows[i] = buf
    np.testing.assert_allclose(rows, obs, rtol=0, atol=2e-7)
