"""Robot-centred per-row grad/Hess phi (core.navigation) and the sampled flow displacement (core.flow)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rantzer_envs.core import navigation as nav
from rantzer_envs.core.flow import flow_step, integrate_flow, sampled_flow_displacement
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, paper_fig1, paper_fig1_narrow, random_scene

PROFILES = (
    RepulsiveProfile(k_r=0.0024665, c=0.3, d=1.0),
    RepulsiveProfile(k_r=0.5, c=0.2, d=0.6),
)


def _tables(
    rng: np.random.Generator, scene: NavScene, q: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-row sensed tables of ``k`` rows: each row gets a random subset of the obstacles in shuffled row
    order, and its padding rows hold garbage (which must contribute nothing)."""
    m = len(scene.obstacles)
    offsets = rng.uniform(-0.2, 0.2, (len(q), k, 2))  # garbage, some of it "inside" a radius below
    radii = rng.uniform(0.0, 1.0, (len(q), k))
    valid = np.zeros((len(q), k), dtype=bool)
    for b in range(len(q)):
        chosen = rng.permutation(m)[: rng.integers(0, min(m, k) + 1)]
        slots = rng.permutation(k)[: len(chosen)]
        offsets[b, slots] = scene.centers[chosen] - q[b]
        radii[b, slots] = scene.inflated_radii[chosen]
        valid[b, slots] = True
    return offsets, radii, valid, np.asarray(scene.goal) - q


def _free_points(scene: NavScene, rng: np.random.Generator, count: int) -> np.ndarray:
    """Free points, half of them within 0.6 of an obstacle surface (inside most repulsion zones)."""
    assert scene.arena is not None
    pts = rng.uniform(scene.arena[0], scene.arena[1], (4 * count, 2))
    k = rng.integers(len(scene.obstacles), size=4 * count)
    angle = rng.uniform(0, 2 * np.pi, size=4 * count)
    rho = scene.inflated_radii[k] + rng.uniform(0.0, 0.6, size=4 * count)
    near = scene.centers[k] + rho[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    pts = np.where((np.arange(4 * count) % 2 == 0)[:, None], pts, near)
    return pts[np.all(scene.betas(pts) > 1e-3, axis=-1)][:count]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("profile", PROFILES)
def test_local_grad_and_hess_equal_the_global_ones_row_by_row(seed: int, profile: RepulsiveProfile) -> None:
    rng = np.random.default_rng(seed)
    scene = random_scene(rng, num_obstacles=6, narrow_gap_prob=0.5, robot_radius=0.1 * seed, repulsion=profile)
    q = _free_points(scene, rng, 300)
    offsets, radii, valid, goal_offset = _tables(rng, scene, q, 8)
    gains = rng.uniform(0.01, 2.0, len(q))
    grad = nav.local_grad_phi(goal_offset, offsets, radii, valid, gains, profile)
    hess = nav.local_hess_phi(goal_offset, offsets, radii, valid, gains, profile)
    both = nav.local_grad_hess_phi(goal_offset, offsets, radii, valid, gains, profile)
    np.testing.assert_array_equal(both[0], grad)
    np.testing.assert_array_equal(both[1], hess)
    assert grad.shape == (len(q), 2) and hess.shape == (len(q), 2, 2)
    in_zone = 0
    for b in range(len(q)):
        v = valid[b]
        # the subset of obstacles the row senses, in the row's own (shuffled) order, at the robot
        centers = q[b] + offsets[b][v]
        args = (scene.goal, gains[b], centers, radii[b][v], profile)
        np.testing.assert_allclose(grad[b], nav.grad_phi(q[b], *args), rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(hess[b], nav.hess_phi(q[b], *args), rtol=1e-11, atol=1e-12)
        in_zone += int(np.any(nav.obstacle_betas(q[b], centers, radii[b][v]) < profile.d))
    assert in_zone > 30  # the comparison covers rows inside repulsion zones, not only the attraction


def test_local_functions_broadcast_over_leading_axes_and_gains() -> None:
    rng = np.random.default_rng(5)
    scene = paper_fig1()
    q = _free_points(scene, rng, 12)
    offsets, radii, valid, goal_offset = _tables(rng, scene, q, 4)
    shaped = [a.reshape(3, 4, *a.shape[1:]) for a in (goal_offset, offsets, radii, valid)]
    flat = nav.local_grad_phi(goal_offset, offsets, radii, valid, 0.3, scene.repulsion)
    grid = nav.local_grad_phi(*shaped, 0.3, scene.repulsion)
    np.testing.assert_array_equal(grid.reshape(12, 2), flat)
    per_row = nav.local_hess_phi(goal_offset, offsets, radii, valid, np.full(12, 0.3), scene.repulsion)
    np.testing.assert_array_equal(per_row, nav.local_hess_phi(goal_offset, offsets, radii, valid, 0.3, scene.repulsion))
    one = nav.local_grad_phi(goal_offset[0], offsets[0], radii[0], valid[0], 0.3, scene.repulsion)
    np.testing.assert_array_equal(one, flat[0])
    # valid=None: every row is an obstacle
    all_rows = nav.local_grad_phi(
        goal_offset[:1], offsets[:1, valid[0]], radii[:1, valid[0]], None, 0.3, scene.repulsion
    )
    np.testing.assert_allclose(all_rows[0], flat[0], rtol=1e-13, atol=1e-15)


def test_local_betas_and_inside_rows() -> None:
    scene = paper_fig1()
    q = np.array([[0.05, -3.0], [0.2, 0.1]])  # free; inside the middle obstacle
    offsets = scene.centers[None] - q[:, None]
    radii = np.broadcast_to(scene.inflated_radii, (2, 3))
    np.testing.assert_allclose(nav.local_betas(offsets, radii), scene.betas(q), rtol=1e-14)
    grad = nav.local_grad_phi(np.asarray(scene.goal) - q, offsets, radii, None, 0.2, scene.repulsion)
    assert np.all(np.isfinite(grad[0])) and np.all(np.isnan(grad[1]))
    # the same overlapping row marked as padding contributes nothing
    valid = np.array([[True, True, True], [True, False, True]])
    grad = nav.local_grad_phi(np.asarray(scene.goal) - q, offsets, radii, valid, 0.2, scene.repulsion)
    assert np.all(np.isfinite(grad))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"goal_offset": np.zeros(3)}, "goal_offset"),
        ({"obstacle_offsets": np.zeros((2, 4, 3))}, "obstacle_offsets"),
        ({"obstacle_offsets": np.zeros((3, 4, 2))}, "obstacle_offsets"),
        ({"radii": np.zeros((2, 3))}, "radii"),
        ({"valid": np.ones((2, 5), dtype=bool)}, "valid"),
        ({"k_a": np.ones(3)}, "k_a"),
    ],
)
def test_local_shapes_are_checked(kwargs: dict, match: str) -> None:
    args = {
        "goal_offset": np.zeros((2, 2)),
        "obstacle_offsets": np.ones((2, 4, 2)),
        "radii": np.full((2, 4), 0.5),
        "valid": np.ones((2, 4), dtype=bool),
        "k_a": 0.2,
        "profile": PROFILES[0],
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        nav.local_grad_phi(**args)


# -- the sampled flow -----------------------------------------------------------------------------------------


def test_flow_step_is_one_step_of_integrate_flow() -> None:
    scene = paper_fig1()
    rng = np.random.default_rng(3)
    q = _free_points(scene, rng, 50)
    args = (scene.goal, 0.2, scene.centers, scene.radii, scene.repulsion)

    def free(x: np.ndarray) -> np.ndarray:
        return np.all(scene.betas(x) > 0, axis=-1)

    grad, hess = nav.grad_phi(q, *args), nav.hess_phi(q, *args)
    new, delta = flow_step(q, grad, hess, dt=0.05, max_speed=1.0, free_fn=free, closed_form=True)
    ref = integrate_flow(
        lambda x: nav.grad_phi(x, *args),
        q,
        converged_fn=lambda x: np.zeros(len(x), dtype=bool),
        dt=0.05,
        max_speed=1.0,
        max_steps=1,
        stall_speed=0.0,
        hess_fn=lambda x: nav.hess_phi(x, *args),
        free_fn=free,
    )
    np.testing.assert_array_equal(new, ref.final)
    np.testing.assert_array_equal(new, q + delta)
    assert np.all(np.linalg.norm(delta, axis=1) <= 0.05 + 1e-15)


def _observed(scene: NavScene, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = len(scene.obstacles)
    return (
        np.asarray(scene.goal) - q,
        scene.centers[None] - q[:, None],
        np.broadcast_to(scene.inflated_radii, (len(q), m)).copy(),
    )


@pytest.mark.parametrize("scene", [paper_fig1(), paper_fig1_narrow()], ids=["fig1", "fig1-narrow"])
def test_displacement_equals_integrate_flow_in_the_global_frame(scene: NavScene) -> None:
    """The robot-centred frame shifted by the displacement is exact: same steps as the global flow."""
    rng = np.random.default_rng(7)
    q = _free_points(scene, rng, 200)
    k_a, dt, substeps = 0.2, 0.1, 8
    goal_offset, offsets, radii = _observed(scene, q)
    s = sampled_flow_displacement(
        goal_offset, offsets, radii, None, k_a, scene.repulsion, dt=dt, max_speed=1.0, substeps=substeps
    )
    args = (scene.goal, k_a, scene.centers, scene.radii, scene.repulsion)
    ref = integrate_flow(
        lambda x: nav.grad_phi(x, *args),
        q,
        converged_fn=lambda x: np.zeros(len(x), dtype=bool),
        dt=dt / substeps,
        max_speed=1.0,
        max_steps=substeps,
        stall_speed=0.0,
        hess_fn=lambda x: nav.hess_phi(x, *args),
        free_fn=lambda x: np.all(scene.betas(x) > 0, axis=-1),
    )
    np.testing.assert_allclose(s, ref.final - q, rtol=0, atol=1e-12)
    assert np.all(np.linalg.norm(s, axis=1) <= dt + 1e-12)
    saturated = np.linalg.norm(s, axis=1) > 0.99 * dt
    assert 10 < saturated.sum() < len(q)  # both regimes occur


def test_displacement_of_the_attraction_alone_is_the_implicit_euler_solution() -> None:
    """No obstacles, no saturation: s = g (1 - (1 + 2 k h)^-n), converging to g (1 - exp(-2 k dt))."""
    g = np.array([[0.03, -0.02], [0.0, 0.01]])
    k_a, dt = 0.8, 0.1
    empty = np.zeros((2, 0, 2)), np.zeros((2, 0))
    errors = []
    for n in (1, 4, 16, 64):
        s = sampled_flow_displacement(g, *empty, None, k_a, PROFILES[0], dt=dt, max_speed=1.0, substeps=n)
        np.testing.assert_allclose(s, g * (1 - (1 + 2 * k_a * dt / n) ** -n), rtol=1e-12)
        errors.append(np.abs(s - g * (1 - np.exp(-2 * k_a * dt))).max())
    assert all(b < 0.3 * a for a, b in itertools.pairwise(errors))  # first order in h


def test_displacement_never_enters_or_cuts_an_obstacle() -> None:
    """Starts a hair outside the surface (enormous gradients): s and the whole segment 0 -> s stay free."""
    scene = random_scene(np.random.default_rng(11), num_obstacles=8, narrow_gap_prob=0.8)
    rng = np.random.default_rng(2)
    k = rng.integers(len(scene.obstacles), size=2000)
    angle = rng.uniform(0, 2 * np.pi, size=2000)
    rho = scene.inflated_radii[k] + 10.0 ** rng.uniform(-9, -1, size=2000)
    q = scene.centers[k] + rho[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    q = q[np.all(scene.betas(q) > 0, axis=-1)]
    goal_offset, offsets, radii = _observed(scene, q)
    for substeps in (1, 8):
        s = sampled_flow_displacement(
            goal_offset, offsets, radii, None, 2.0, scene.repulsion, dt=0.1, max_speed=1.0, substeps=substeps
        )
        assert np.all(np.isfinite(s)) and np.all(np.linalg.norm(s, axis=1) <= 0.1 + 1e-12)
        along = q[:, None] + np.linspace(0, 1, 101)[None, :, None] * s[:, None]
        assert np.all(scene.betas(along) > 0)
        assert np.all(np.linalg.norm(s, axis=1) > 0)  # no start is left stuck
        # where the repulsion dominates (a hair from the surface) the robot moves away from it
        before = np.min(np.linalg.norm(offsets, axis=2) - radii, axis=1)
        after = np.min(np.linalg.norm(offsets - s[:, None], axis=2) - radii, axis=1)
        hair = before < 1e-6
        assert hair.sum() > 500 and np.all(after[hair] > before[hair])


def test_displacement_is_nan_for_a_robot_inside_and_checks_its_arguments() -> None:
    scene = paper_fig1()
    q = np.array([[0.05, -3.0], [0.2, 0.1]])
    goal_offset, offsets, radii = _observed(scene, q)
    kw = {"dt": 0.1, "max_speed": 1.0, "substeps": 4}
    s = sampled_flow_displacement(goal_offset, offsets, radii, None, 0.2, scene.repulsion, **kw)
    assert np.all(np.isfinite(s[0])) and np.all(np.isnan(s[1]))
    for name, bad in (("dt", 0.0), ("max_speed", -1.0), ("substeps", 0), ("substeps", 2.5)):
        with pytest.raises(ValueError, match=name):
            sampled_flow_displacement(goal_offset, offsets, radii, None, 0.2, scene.repulsion, **{**kw, name: bad})
    with pytest.raises(ValueError, match="goal_offset"):
        sampled_flow_displacement(goal_offset[0], offsets[0], radii[0], None, 0.2, scene.repulsion, **kw)
