"""The unicycle and differential-drive kinematics (docs/theory.md, "Robots that cannot move sideways")."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.core.kinematics import (
    Kinematics,
    diff_drive_to_unicycle,
    offset_point,
    offset_point_command,
    unicycle_motion,
    wrap_angle,
)


def test_straight_line_equals_the_closed_form() -> None:
    state = np.array([0.3, -0.2, 0.7])
    t = np.linspace(0.0, 5.0, 51)
    out = unicycle_motion(state, 0.8, 0.0, t)
    expect = state[:2] + 0.8 * t[:, None] * np.array([np.cos(0.7), np.sin(0.7)])
    np.testing.assert_allclose(out[:, :2], expect, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(out[:, 2], 0.7)


def test_circle_equals_the_closed_form() -> None:
    # (v, omega) held: a circle of radius v / omega about q + (v / omega) e_perp(theta)
    v, omega, theta = 0.6, 1.3, -0.4
    state = np.array([1.0, 2.0, theta])
    radius = v / omega
    centre = state[:2] + radius * np.array([-np.sin(theta), np.cos(theta)])
    t = np.linspace(0.0, 20.0, 401)
    out = unicycle_motion(state, v, omega, t)
    ang = theta + omega * t
    expect = centre + radius * np.stack([np.sin(ang), -np.cos(ang)], axis=1)
    np.testing.assert_allclose(out[:, :2], expect, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, 2], ang, rtol=0, atol=1e-15)


def test_composition_of_steps_is_the_whole_arc() -> None:
    state = np.array([0.0, 0.0, 0.2])
    one = state
    for _ in range(10):
        one = unicycle_motion(one, -0.9, 2.1, 0.1)
    np.testing.assert_allclose(one, unicycle_motion(state, -0.9, 2.1, 1.0), rtol=0, atol=1e-13)


@pytest.mark.parametrize("omega", [1e-6, 1e-9, 1e-12, -1e-15])
def test_the_straight_line_limit_loses_no_precision(omega: float) -> None:
    # the naive arc (v / omega)(sin(theta + omega t) - sin theta, ...) loses all digits here
    state = np.array([0.0, 0.0, 0.3])
    out = unicycle_motion(state, 1.0, omega, 1.0)
    # second-order expansion: q(t) = q + v t e + (v omega t^2 / 2) e_perp + O(omega^2)
    e, n = np.array([np.cos(0.3), np.sin(0.3)]), np.array([-np.sin(0.3), np.cos(0.3)])
    np.testing.assert_allclose(out[:2], e + 0.5 * omega * n, rtol=0, atol=1e-15 + omega**2)


def test_batched_motion_equals_rows() -> None:
    rng = np.random.default_rng(3)
    states = rng.normal(size=(64, 3))
    v, omega = rng.normal(size=64), rng.normal(size=64) * np.where(rng.random(64) < 0.3, 0.0, 1.0)
    out = unicycle_motion(states, v, omega, 0.1)
    for i in range(64):
        np.testing.assert_array_equal(out[i], unicycle_motion(states[i], v[i], omega[i], 0.1))


def test_diff_drive_maps_to_the_unicycle() -> None:
    v, omega = diff_drive_to_unicycle(np.array([0.4, -1.0, 1.0]), np.array([0.4, 1.0, 0.5]), 0.5)
    np.testing.assert_allclose(v, [0.4, 0.0, 0.75])
    np.testing.assert_allclose(omega, [0.0, 4.0, -1.0])
    # each wheel moves on its own circle: its track is the unicycle's offset by +-b/2 along e_perp
    kin = Kinematics("diff_drive", v_max=1.0, wheel_base=0.5)
    cv, cw = kin.command(np.array([0.2, 0.9]))
    state = np.array([0.0, 0.0, 0.0])
    for t in (0.3, 1.0):
        q = unicycle_motion(state, cv, cw, t)
        right = q[:2] - 0.25 * np.array([-np.sin(q[2]), np.cos(q[2])])
        right_path = unicycle_motion(np.array([0.0, -0.25, 0.0]), 0.9, cw, t)[:2]
        np.testing.assert_allclose(right, right_path, atol=1e-14)


def test_unicycle_command_clips_scales_and_limits() -> None:
    kin = Kinematics("unicycle", v_max=2.0, omega_max=0.6, forward_only=True, accel_max=1.0, alpha_max=3.0)
    v, omega = kin.command(np.array([[0.5, -2.0], [-0.5, 0.5]]))
    np.testing.assert_allclose(v, [1.0, 0.0])
    np.testing.assert_allclose(omega, [-0.6, 0.3])
    v, omega = kin.command(np.array([1.0, 1.0]), previous=(0.0, 0.5), dt=0.1)
    assert (float(v), float(omega)) == pytest.approx((0.1, 0.6))
    with pytest.raises(ValueError, match="action"):
        kin.command(np.array([np.nan, 0.0]))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"omega_max": 0.0}, "omega_max"),
        ({"omega_max": -1.0}, "omega_max"),
        ({"kind": "bicycle"}, "kinematics"),
        ({"kind": "diff_drive", "wheel_base": 0.0}, "wheel_base"),
        ({"v_max": 0.0}, "v_max"),
        ({"accel_max": -1.0}, "accel_max"),
    ],
)
def test_bad_kinematics_name_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Kinematics(**kwargs)  # type: ignore[arg-type]


def test_bad_offset_and_wheel_base_name_the_field() -> None:
    with pytest.raises(ValueError, match="offset"):
        offset_point_command(0.0, np.array([1.0, 0.0]), 0.0)
    with pytest.raises(ValueError, match="wheel_base"):
        diff_drive_to_unicycle(0.0, 1.0, -0.1)


def test_offset_point_moves_with_u_exactly() -> None:
    # p' = v e + l omega e_perp = u for any theta: checked on the exact motion, by its derivative at t = 0
    rng = np.random.default_rng(5)
    states = rng.normal(size=(32, 3))
    u = rng.normal(size=(32, 2))
    v, omega = offset_point_command(states[:, 2], u, 0.2)
    h = 1e-6
    ahead = offset_point(unicycle_motion(states, v, omega, h), 0.2)
    behind = offset_point(unicycle_motion(states, v, omega, -h), 0.2)
    np.testing.assert_allclose((ahead - behind) / (2 * h), u, rtol=0, atol=1e-8)
    assert np.all(np.abs(wrap_angle(np.array([np.pi, -np.pi, 7.0]))) <= np.pi)


def test_offset_point_hold_moves_p_by_the_displacement_exactly() -> None:
    from rantzer_envs.core.kinematics import offset_point_hold

    rng = np.random.default_rng(8)
    states = rng.normal(size=(200, 3))
    s_robot = rng.uniform(-0.15, 0.15, (200, 2))
    v, omega = offset_point_hold(s_robot, 0.1, 0.1)
    c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
    s_world = np.column_stack([c * s_robot[:, 0] - s * s_robot[:, 1], s * s_robot[:, 0] + c * s_robot[:, 1]])
    moved = offset_point(unicycle_motion(states, v, omega, 0.1), 0.1) - offset_point(states, 0.1)
    np.testing.assert_allclose(moved, s_world, rtol=0, atol=1e-14)
    # small displacements: the feedback linearisation
    v, omega = offset_point_hold(np.array([1e-9, 2e-9]), 0.1, 0.1)
    assert v == pytest.approx(1e-8, rel=1e-6) and omega == pytest.approx(2e-7, rel=1e-6)


@pytest.mark.parametrize("kind", ["unicycle", "diff_drive"])
def test_the_scalar_twins_equal_the_arrays(kind: str) -> None:
    from rantzer_envs.core.kinematics import unicycle_motion_xy

    rng = np.random.default_rng(13)
    kin = Kinematics(kind, v_max=1.5, omega_max=0.7, forward_only=kind == "unicycle", accel_max=2.0, alpha_max=1.0)
    for _ in range(300):
        a = rng.uniform(-1.5, 1.5, 2)
        prev = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)))
        v, w = kin.command(a, prev, 0.1)
        assert kin.command_xy(float(a[0]), float(a[1]), prev, 0.1) == (float(v), float(w))
        state = rng.normal(size=3)
        omega = 0.0 if rng.random() < 0.2 else float(rng.normal())
        expect = unicycle_motion(state, float(v), omega, 0.1)
        np.testing.assert_allclose(
            unicycle_motion_xy(*state.tolist(), float(v), omega, 0.1), expect, rtol=0, atol=1e-15
        )


def test_the_carried_heading_stays_the_heading_over_a_long_rollout() -> None:
    from rantzer_envs.core.kinematics import unicycle_motion_trig, unicycle_motion_trig_xy

    rng = np.random.default_rng(21)
    rows = 32
    state = np.zeros((rows, 3))
    state[:, 2] = rng.uniform(-np.pi, np.pi, rows)
    c, s = np.cos(state[:, 2]), np.sin(state[:, 2])
    for k in range(5000):
        v, omega = rng.uniform(-1.0, 1.0, rows), rng.uniform(-3.0, 3.0, rows)
        omega[: rows // 4] = 0.0  # straight lines too (sinc at 0)
        t = rng.uniform(0.0, 0.1, rows)
        expect = unicycle_motion(state, v, omega, t)  # from theta: the sines and cosines evaluated
        moved, c1, s1 = unicycle_motion_trig(state, c, s, v, omega, t)
        np.testing.assert_allclose(moved, expect, rtol=0, atol=1e-12)
        if k % 500 == 0:  # the one-robot twin
            i = k % rows
            one = unicycle_motion_trig_xy(*state[i].tolist(), float(c[i]), float(s[i]), v[i], omega[i], t[i])
            np.testing.assert_allclose(one, [*moved[i], c1[i], s1[i]], rtol=0, atol=1e-15)
        c, s = c1, s1
        state = moved
        state[:, 2] = wrap_angle(state[:, 2])
    # no drift: the carried cosines and sines are those of the heading, of norm 1
    np.testing.assert_allclose(c, np.cos(state[:, 2]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s, np.sin(state[:, 2]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(c * c + s * s, 1.0, rtol=0, atol=1e-15)


def test_the_arc_on_columns_is_the_arc_on_states() -> None:
    """unicycle_motion_trig_cols: the same bits as unicycle_motion_trig, into new arrays or into given ones
    (the new cosines and sines written over the old ones, as the batched env does)."""
    from rantzer_envs.core.kinematics import unicycle_motion_trig, unicycle_motion_trig_cols

    rng = np.random.default_rng(8)
    rows = 64
    state = np.column_stack([rng.uniform(-3.0, 3.0, (rows, 2)), rng.uniform(-np.pi, np.pi, rows)])
    v, omega, t = rng.uniform(-1.0, 1.0, rows), rng.uniform(-3.0, 3.0, rows), rng.uniform(0.0, 0.1, rows)
    omega[:8] = 0.0
    t[8:12] = 0.0
    c, s = np.cos(state[:, 2]), np.sin(state[:, 2])
    moved, c1, s1 = unicycle_motion_trig(state, c, s, v, omega, t)
    want = [moved[:, 0], moved[:, 1], moved[:, 2], c1, s1]
    got = unicycle_motion_trig_cols(state[:, 0], state[:, 1], state[:, 2], c, s, v, omega, t)
    xy, cc, ss = np.empty((rows, 2)), c.copy(), s.copy()
    into = unicycle_motion_trig_cols(
        state[:, 0], state[:, 1], state[:, 2], cc, ss, v, omega, t, (xy[:, 0], xy[:, 1], None), (cc, ss)
    )
    for a, b, d in zip(want, got, into):
        assert a.tobytes() == np.ascontiguousarray(b).tobytes() == np.ascontiguousarray(d).tobytes()
    assert xy.tobytes() == moved[:, :2].copy().tobytes() and cc.tobytes() == c1.tobytes()
