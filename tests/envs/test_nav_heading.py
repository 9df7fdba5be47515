"""The unicycle step and the robot-frame observation of RantzerNav (:mod:`rantzer_envs.envs.nav.heading`)."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_the_frame_sensing_equals_the_rotated_sensing() -> None:
    """The table sensed in the robots' frames (``sense_geometry(frame=)``, ``wall_rows_frame``) holds the
    rotations of the world-frame offsets bit for bit (float64, then rounded once), the padding rows the
    rotated zeros, with robots inside and outside the arena."""
    from rantzer_envs.core.kinematics import rotate
    from rantzer_envs.world.contact import Discs, geometry
    from rantzer_envs.world.sensing import sense_geometry
    from rantzer_envs.world.walls import wall_rows, wall_rows_frame

    rng = np.random.default_rng(8)
    for n, c, k in ((64, 6, 4), (64, 3, 5), (5, 6, 4), (64, 0, 3)):
        q = rng.uniform(-2.2, 2.2, (n, 2))
        cx, cy = rng.uniform(-2.5, 2.5, (c, n)), rng.uniform(-2.5, 2.5, (c, n))
        rad = rng.uniform(0.05, 0.3, (c, n))
        discs = Discs(cx, cy, rad, rad * rad)
        geo = geometry(q, discs)
        theta = rng.uniform(-np.pi, np.pi, n)
        theta[:3] = (0.0, np.pi / 2, -np.pi)
        cos, sin = np.cos(theta), np.sin(theta)
        lo, hi = np.full((n, 2), -2.0), np.full((n, 2), 2.0)
        for sensing_range in (0.3, 1.5, 9.0):
            got = np.zeros((n, k, 4), np.float32)
            sense_geometry(q, geo.ox, geo.oy, geo.d2, geo.surface, rad, k, sensing_range, 0.01, True, got, (cos, sin))
            world = sense_geometry(q, geo.ox, geo.oy, geo.d2, geo.surface, rad, k, sensing_range, 0.01)
            want = world.rows.copy()
            want[..., 0], want[..., 1] = rotate(cos[:, None], sin[:, None], want[..., 0], want[..., 1])
            assert got.tobytes() == want.astype(np.float32).tobytes()
            for inside in (True, False):
                qq = np.clip(q, -2.0, 2.0) if inside else q
                walls = np.zeros((n, 4, 3), np.float32)
                wall_rows_frame(qq, lo, hi, sensing_range, 0.1, cos, sin, walls)
                w64 = wall_rows(qq, lo, hi, sensing_range, 0.1)
                w64[..., 0], w64[..., 1] = rotate(cos[:, None], sin[:, None], w64[..., 0], w64[..., 1])
                assert walls.tobytes() == w64.astype(np.float32).tobytes()


def test_the_few_colliding_rows_back_off_as_the_numpy_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    """held_time: a few colliding rows backed off on Python floats give the numpy back-off bit for bit
    (speeds zero, negative, too slow to back off by the skin, contacts at 0)."""
    import rantzer_envs.envs.nav.heading as heading

    rng = np.random.default_rng(4)
    v = np.concatenate([rng.uniform(-2.0, 2.0, 9), [0.0, -0.0, 1e-9, -1e-9, 5.0]])
    t = np.concatenate([rng.uniform(0.0, 0.1, 9), [0.0, 0.05, 0.1, 1e-12, 0.0]])
    t[:4] = 0.1  # no contact
    out = {}
    for few in (0, 10**6):
        monkeypatch.setattr(heading, "_FEW_HITS", few)
        out[few] = heading.held_time(v, 0.1, t)
    assert out[0][0].tobytes() == out[10**6][0].tobytes()
    np.testing.assert_array_equal(out[0][1], out[10**6][1])


def test_the_frame_buffer_holds_the_padding_rotated_zeros() -> None:
    """frame_buffer: zeros but the table rows' offsets, which hold the rotated zeros (sensing.rotated_zeros,
    signs included) of every heading, including the signed zeros of the cosine and the sine."""
    from rantzer_envs.envs.nav.heading import frame_buffer, frame_templates
    from rantzer_envs.world.sensing import rotated_zeros

    layout = NavObservationLayout("table", max_obstacles=3, walls=True)
    theta = np.random.default_rng(2).uniform(-np.pi, np.pi, 12)
    c = np.concatenate([np.cos(theta), [0.0, -0.0, 0.0, -0.0, 1.0, -1.0]])
    s = np.concatenate([np.sin(theta), [0.0, 0.0, -0.0, -0.0, -0.0, -0.0]])
    buf = frame_buffer(frame_templates(layout), c, s)
    want = np.zeros((c.size, layout.size), dtype=np.float32)
    _, rows, *_ = layout.table_views(want)
    zx, zy = rotated_zeros(c, s)
    rows[:, :, 0] = zx[:, None]
    rows[:, :, 1] = zy[:, None]
    assert buf.dtype == np.float32
    assert buf.tobytes() == want.tobytes()
