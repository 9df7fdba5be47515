"""Batched gradient flow (core.flow) and the scene flows built on it (rantzer_envs.audit.flows)."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.audit.flows import formation_flow, navigation_flow
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.flow import FlowOutcome, FlowResult, integrate_flow
from rantzer_envs.scenes import (
    NavScene,
    formation_from_dict,
    gap_trap,
    paper_fig1,
    paper_fig1_narrow,
    paper_fig2,
    random_scene,
)


def _single(scene: NavScene, k_a: float) -> tuple[FlowOutcome, np.ndarray]:
    assert scene.start is not None
    result = navigation_flow(scene, k_a, [scene.start])
    return FlowOutcome(int(result.outcome[0])), result.final[0]


def test_paper_fig1_reaches_goal_at_0_2() -> None:
    scene = paper_fig1()
    outcome, final = _single(scene, 0.2)
    assert outcome is FlowOutcome.CONVERGED
    assert np.linalg.norm(final - np.asarray(scene.goal)) < 0.05


def test_paper_fig1_stalls_in_the_right_gap_at_0_02() -> None:
    scene = paper_fig1()
    outcome, final = _single(scene, 0.02)
    assert outcome is FlowOutcome.STALLED
    assert np.linalg.norm(final - np.asarray(scene.goal)) > 2.0
    # trapped at the gap between the middle (0, 0) and the right (1.1, 0) obstacle
    # (docs/theory.md, "Figure 1 of the paper")
    assert 0.5 < final[0] < 0.6 and -1.0 < final[1] < 0.5
    assert np.all(scene.betas(final) > 0)


def test_paper_fig1_narrow_stalls_even_at_ten_times_the_bound() -> None:
    scene = paper_fig1_narrow()
    bound = gain_bound_single(scene.repulsion, scene.radii)
    outcome, final = _single(scene, 10 * bound)
    assert outcome is FlowOutcome.STALLED
    assert np.linalg.norm(final - np.asarray(scene.goal)) > 2.0


@pytest.mark.parametrize("factor", [2.0, 10.0])
def test_gap_trap_beats_the_bound(factor: float) -> None:
    """docs/theory.md, "The gap trap": at k_a = 2 M m1 and 10 M m1 the robot is held on the axis above the gap."""
    scene = gap_trap()
    bound = gain_bound_single(scene.repulsion, scene.radii)
    assert bound == pytest.approx(0.1407, abs=1e-4)
    outcome, final = _single(scene, factor * bound)
    assert outcome is FlowOutcome.STALLED
    assert abs(final[0]) < 1e-6 and final[1] > 0.0
    # a strict local minimum: the gradient (nearly) vanishes there
    from rantzer_envs.core.navigation import grad_phi

    g = grad_phi(final, scene.goal, factor * bound, scene.centers, scene.radii, scene.repulsion)
    assert np.linalg.norm(g) < 0.1 * 2 * factor * bound * 0.05


def _free_starts(scene: NavScene, count: int, seed: int) -> np.ndarray:
    assert scene.arena is not None
    rng = np.random.default_rng(seed)
    lo, hi = np.array(scene.arena[0]), np.array(scene.arena[1])
    pts = rng.uniform(lo, hi, size=(3 * count, 2))
    pts = pts[np.all(scene.betas(pts) > 0, axis=-1)][:count]
    assert len(pts) == count
    return pts


def _near_surface_starts(scene: NavScene, count: int, seed: int) -> np.ndarray:
    """Starts a hair outside the obstacles, where |grad phi| is enormous."""
    rng = np.random.default_rng(seed)
    k = rng.integers(len(scene.obstacles), size=count)
    angle = rng.uniform(0, 2 * np.pi, size=count)
    gap = 10.0 ** rng.uniform(-9, -2, size=count)
    rho = scene.inflated_radii[k] + gap
    pts = scene.centers[k] + rho[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    return pts[np.all(scene.betas(pts) > 0, axis=-1)]


@pytest.mark.slow
def test_ten_thousand_starts_never_end_inside_an_obstacle() -> None:
    scene = random_scene(np.random.default_rng(11), num_obstacles=8, narrow_gap_prob=0.6)
    starts = np.concatenate([_free_starts(scene, 9000, 1), _near_surface_starts(scene, 1000, 2)])
    assert len(starts) >= 9900
    result = navigation_flow(scene, 0.05, starts, max_steps=300)
    assert result.final.shape == starts.shape
    assert np.all(np.isfinite(result.final))
    assert np.all(scene.betas(result.final) > 0)
    # and a second scene, the narrow preset, at a high gain
    narrow = paper_fig1_narrow()
    starts = np.concatenate([_free_starts(narrow, 3000, 3), _near_surface_starts(narrow, 500, 4)])
    result = navigation_flow(narrow, 0.5, starts, max_steps=200)
    assert np.all(np.isfinite(result.final)) and np.all(narrow.betas(result.final) > 0)


def test_batched_equals_one_at_a_time() -> None:
    scene = paper_fig1()
    starts = np.concatenate([_free_starts(scene, 10, 5), [scene.start], _near_surface_starts(scene, 3, 6)])
    batched = navigation_flow(scene, 0.03, starts, max_steps=1500)
    outcomes = set(batched.outcome.tolist())
    assert len(outcomes) >= 2  # the comparison covers several kinds of endings
    for b, start in enumerate(starts):
        single = navigation_flow(scene, 0.03, start[None], max_steps=1500)
        np.testing.assert_allclose(single.final[0], batched.final[b], rtol=0, atol=1e-12)
        assert single.outcome[0] == batched.outcome[b]
        assert single.steps[0] == batched.steps[b]
        assert single.path_length[0] == pytest.approx(batched.path_length[b], rel=1e-12)


def test_flow_result_shapes_and_types() -> None:
    scene = paper_fig1()
    starts = _free_starts(scene, 7, 8)
    result = navigation_flow(scene, 0.2, starts, max_steps=50)
    assert isinstance(result, FlowResult)
    assert result.final.shape == (7, 2)
    for arr in (result.outcome, result.steps, result.path_length):
        assert arr.shape == (7,)
    assert result.outcome.dtype.kind == "i" and result.steps.dtype.kind == "i"
    assert set(result.outcome.tolist()) <= {int(o) for o in FlowOutcome}
    assert result.converged.shape == (7,) and result.converged.dtype == bool
    assert np.all(result.steps <= 50) and np.all(result.path_length >= 0)
    # the path is at least as long as the displacement
    assert np.all(result.path_length >= np.linalg.norm(result.final - starts, axis=1) - 1e-12)
    np.testing.assert_array_equal(result.converged, result.outcome == FlowOutcome.CONVERGED)


def test_formation_flow_shapes_and_convergence() -> None:
    spec = paper_fig2()
    assert spec.start is not None
    starts = np.array([spec.start, np.array(spec.start) * 0.5])
    result = formation_flow(spec, 2.0, starts, dt=0.05, max_steps=3000, max_speed=0.05)
    assert result.final.shape == (2, 4, 2)
    assert result.outcome.shape == (2,)
    assert np.all(result.converged)


def test_formation_flow_with_large_robots() -> None:
    """Robots of radius >= 0.5 move too (the free-space test once flagged every state as a collision)."""
    spec = formation_from_dict(
        {
            "num_robots": 3,
            "robot_radius": 0.6,
            "edges": [[0, 1], [1, 2]],
            "offsets": [[-3.0, 0.0], [-3.0, 0.0]],
            "sensing_range": 2.0,
            "repulsion": {"k_r": 0.01, "c": 0.1, "d": 0.5},
        }
    )
    starts = (spec.desired + np.array([[0.5, 0.5], [0.0, -0.5], [0.3, 0.2]]))[None]
    result = formation_flow(spec, 1.0, starts, max_steps=2000)
    assert result.outcome.tolist() == [FlowOutcome.CONVERGED]


def test_formation_flow_validation() -> None:
    spec = paper_fig2()
    assert spec.start is not None
    with pytest.raises(ValueError, match="k_f"):
        formation_flow(spec, 0.0, [spec.start])
    with pytest.raises(ValueError, match=r"starts has shape \(4, 2\)"):
        formation_flow(spec, 1.0, spec.start)
    overlapping = np.array(spec.start)
    overlapping[1] = overlapping[0] + 1e-4
    with pytest.raises(ValueError, match=r"starts\[1\]: robots overlap"):
        formation_flow(spec, 1.0, np.array([spec.start, overlapping]))


def test_integrate_flow_on_a_quadratic_bowl() -> None:
    """Explicit and implicit steps both converge to the minimum of |q - m|^2 from a batch of starts."""
    m = np.array([1.0, -2.0])

    def grad(q: np.ndarray) -> np.ndarray:
        return 2 * (q - m)

    def hess(q: np.ndarray) -> np.ndarray:
        return np.broadcast_to(2 * np.eye(2), (q.shape[0], 2, 2)).copy()

    def near(q: np.ndarray) -> np.ndarray:
        return np.linalg.norm(q - m, axis=-1) < 1e-3

    q0 = np.random.default_rng(0).uniform(-5, 5, size=(50, 2))
    q0_copy = q0.copy()
    for hess_fn in (None, hess):
        res = integrate_flow(
            grad,
            q0,
            converged_fn=near,
            dt=0.1,
            max_speed=2.0,
            max_steps=500,
            stall_speed=1e-6,
            hess_fn=hess_fn,
        )
        assert np.all(res.converged)
        # the speed cap holds: never more than max_speed * dt per step
        assert np.all(res.path_length <= res.steps * 0.2 + 1e-12)
    np.testing.assert_array_equal(q0, q0_copy)


def test_integrate_flow_stalls_at_a_spurious_minimum() -> None:
    """The subharmonic example (x^2-1)^2 + 3y^2 + 0.1(x-1)^2 (docs/theory.md, "What is true"): left minimum stalls."""

    def grad(q: np.ndarray) -> np.ndarray:
        x, y = q[:, 0], q[:, 1]
        return np.stack([4 * x * (x**2 - 1) + 0.2 * (x - 1), 6 * y], axis=-1)

    def near_goal(q: np.ndarray) -> np.ndarray:
        return np.linalg.norm(q - np.array([1.0, 0.0]), axis=-1) < 0.05

    q0 = np.array([[-1.5, 0.5], [1.5, 0.5]])
    res = integrate_flow(grad, q0, converged_fn=near_goal, dt=0.01, max_speed=1.0, max_steps=5000, stall_speed=1e-3)
    assert res.outcome.tolist() == [FlowOutcome.STALLED, FlowOutcome.CONVERGED]
    assert res.final[0, 0] < -0.9


def test_unfinished_when_out_of_steps() -> None:
    scene = paper_fig1()
    assert scene.start is not None
    result = navigation_flow(scene, 0.2, [scene.start], max_steps=3)
    assert result.outcome[0] == FlowOutcome.UNFINISHED and result.steps[0] == 3


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"k_a": 0.0}, "k_a"),
        ({"k_a": float("nan")}, "k_a"),
        ({"dt": 0.0}, "dt"),
        ({"max_speed": -1.0}, "max_speed"),
        ({"max_steps": -1}, "max_steps"),
        ({"patience": 0}, "patience"),
        ({"stall_speed": -1.0}, "stall_speed"),
        ({"starts": [[0.0, 0.0]]}, "starts"),
        ({"starts": [[0.05, -3.0], [np.nan, 0.0]]}, r"starts\[1\]"),
        ({"starts": [[0.0, 0.0, 0.0]]}, "starts"),
    ],
)
def test_navigation_flow_validation(kwargs: dict[str, object], field: str) -> None:
    scene = paper_fig1()
    args: dict[str, object] = {"k_a": 0.2, "starts": [scene.start]}
    args.update(kwargs)
    k_a = args.pop("k_a")
    starts = args.pop("starts")
    with pytest.raises(ValueError, match=field):
        navigation_flow(scene, k_a, starts, **args)  # type: ignore[arg-type]
