"""The goal task's potential phi_G (docs/theory.md, "A formation sent to a goal"): gradient and Hessian trace
against finite differences, the local controller against -(1/2) grad phi_G, and the gain bound's lower bound
on sampled configurations."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.core.bounds import gain_bound_formation
from rantzer_envs.core.formation import (
    gain_bound_goal,
    goal_errors,
    grad_phi_goal,
    local_goal_controller,
    obstacle_betas,
    pair_betas,
    phi_goal,
    sensed_mask,
    trace_hess_phi_goal,
)
from rantzer_envs.scenes.formations import GENERIC_REPULSION, random_formation

R_A = 0.1
S = 0.4
PROFILE = GENERIC_REPULSION


def _world(seed: int) -> tuple[object, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A random shape of 5 robots, 6 obstacles, a goal and robot positions with some pairs and robot-obstacle
    terms inside their zones (on both branches of the profile), none in contact."""
    rng = np.random.default_rng(seed)
    spec = random_formation(5, seed)
    centers = rng.uniform(-2, 2, (6, 2))
    inflated = rng.uniform(0.2, 0.5, 6) + R_A
    goal = rng.uniform(-1, 1, 2)
    while True:
        q = rng.uniform(-2, 2, (5, 2))
        beta_o = obstacle_betas(q, centers, inflated)
        beta = pair_betas(q, R_A) + 10 * np.eye(5)
        if beta_o.min() > 0.005 and beta.min() > 0.005 and (beta_o < PROFILE.d).any():
            return spec, centers, inflated, goal, q


def _phi(q: np.ndarray, spec: object, centers: np.ndarray, inflated: np.ndarray, goal: np.ndarray, k_g: float) -> float:
    return float(
        phi_goal(
            q, spec.edge_array, spec.offset_array, 1.3, PROFILE, R_A, S, spec.desired, goal, k_g, centers, inflated
        )
    )


@pytest.mark.parametrize("seed", range(6))
def test_gradient_and_trace_match_finite_differences(seed: int) -> None:
    spec, centers, inflated, goal, q = _world(seed)
    k_g = 0.7
    grad = grad_phi_goal(
        q, spec.edge_array, spec.offset_array, 1.3, PROFILE, R_A, S, spec.desired, goal, k_g, centers, inflated
    )
    h = 1e-6
    fd = np.zeros_like(q)
    lap = 0.0
    f0 = _phi(q, spec, centers, inflated, goal, k_g)
    hh = 1e-4
    for i in range(q.shape[0]):
        for k in range(2):
            e = np.zeros_like(q)
            e[i, k] = 1.0
            fd[i, k] = (
                _phi(q + h * e, spec, centers, inflated, goal, k_g)
                - _phi(q - h * e, spec, centers, inflated, goal, k_g)
            ) / (2 * h)
            lap += (
                _phi(q + hh * e, spec, centers, inflated, goal, k_g)
                - 2 * f0
                + _phi(q - hh * e, spec, centers, inflated, goal, k_g)
            ) / hh**2
    assert np.allclose(grad, fd, rtol=1e-5, atol=1e-5 * (1 + np.abs(grad).max()))
    trace = trace_hess_phi_goal(q, spec.degrees, 1.3, PROFILE, R_A, S, k_g, centers, inflated)
    assert trace == pytest.approx(lap, rel=1e-4, abs=1e-4 * (1 + abs(lap)))


@pytest.mark.parametrize("seed", range(4))
def test_local_controller_is_minus_half_the_gradient(seed: int) -> None:
    spec, centers, inflated, goal, q = _world(seed)
    k_f, k_g = 1.3, 0.7
    t = spec.table
    errors = q[:, None, :] - q[t.index] - t.offset
    rel = q[None, :, :] - q[:, None, :]  # rel[i, j] = q_j - q_i
    mask = sensed_mask(q, S)
    off = centers[None, :, :] - q[:, None, :]
    ovalid = obstacle_betas(q, centers, inflated) < PROFILE.d
    to_goal = -goal_errors(q, spec.desired, goal)
    u = local_goal_controller(
        errors,
        t.valid,
        rel,
        mask,
        off,
        np.broadcast_to(inflated, ovalid.shape),
        ovalid,
        to_goal,
        k_f,
        k_g,
        PROFILE,
        R_A,
    )
    grad = grad_phi_goal(
        q, spec.edge_array, spec.offset_array, k_f, PROFILE, R_A, S, spec.desired, goal, k_g, centers, inflated
    )
    assert np.allclose(u, -0.5 * grad, rtol=1e-10, atol=1e-10)
    radii = np.broadcast_to(inflated, ovalid.shape)
    capped = local_goal_controller(
        errors, t.valid, rel, mask, off, radii, ovalid, to_goal, k_f, k_g, PROFILE, R_A, attraction_cap=1e-3
    )
    none = local_goal_controller(
        errors, t.valid, rel, mask, off, np.broadcast_to(inflated, ovalid.shape), ovalid, None, 0.0, 0.0, PROFILE, R_A
    )
    assert np.all(np.linalg.norm(capped - none, axis=1) <= 1e-3 * (1 + 1e-12))  # the attraction capped, repulsion kept


def test_sampled_trace_respects_the_lower_bound_and_the_gain_bound() -> None:
    """At every sampled configuration the trace is at least ``4 k_f sum|N| + 4 k_g N - 8 m2 N (N-1) - 8 m1 N A``;
    at ``k_g`` = the bound that lower bound is 0, so the sampled trace is positive, and the bound binds: below
    it some configurations of the worst kind (every robot on the bridge of an obstacle) have a negative trace."""
    rng = np.random.default_rng(0)
    spec = random_formation(4, 3)
    n = 4
    m1_radius = 0.45
    inflated = np.full(1, m1_radius)
    centers = np.zeros((1, 2))
    paper = 1.1 * gain_bound_formation(PROFILE, R_A, spec.degrees)
    m2 = PROFILE.trace_gap(2 * R_A)
    m1 = PROFILE.trace_gap(m1_radius)
    bound = gain_bound_goal(PROFILE, R_A, spec.degrees, paper, inflated)
    assert bound == pytest.approx(max(0.0, 2 * m2 * (n - 1) + 2 * m1 - paper * spec.degrees.sum() / n))
    worst = np.inf
    for _ in range(2000):
        # robots on the bridge of the obstacle (beta in (c, d)), far from each other: the obstacle terms dominate
        beta = rng.uniform(PROFILE.c, PROFILE.d, n)
        angle = np.arange(n) * 2 * np.pi / n + rng.uniform(-0.2, 0.2, n)
        radius = np.sqrt(beta + m1_radius**2)
        q = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
        if (pair_betas(q, R_A) + 10 * np.eye(n)).min() <= 0:
            continue
        for k_f in (paper, 0.01):
            bound = gain_bound_goal(PROFILE, R_A, spec.degrees, k_f, inflated)
            for k_g in (0.0, bound * (1 + 1e-9)):
                trace = float(trace_hess_phi_goal(q, spec.degrees, k_f, PROFILE, R_A, S, k_g, centers, inflated))
                lower = 4 * k_f * spec.degrees.sum() + 4 * k_g * n - 8 * m2 * n * (n - 1) - 8 * m1 * n
                assert trace >= lower - 1e-9 * abs(lower)
                if k_g > 0:
                    assert trace > 0
                elif k_f < paper:
                    worst = min(worst, trace)
    assert worst < 0  # without the goal term the bridge makes the trace negative: the bound is not vacuous
