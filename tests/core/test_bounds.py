"""Gain bounds m1, (6), m2, (11) (docs/theory.md, "The gain bounds"): brute force, paper figures, and the residual
they promise."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.core import formation as fm
from rantzer_envs.core import navigation as nav
from rantzer_envs.core.bounds import gain_bound_formation, gain_bound_single, m1, m2
from rantzer_envs.core.profile import RepulsiveProfile


def brute_force_gap(profile: RepulsiveProfile, big_r: float, samples: int = 400001) -> float:
    """``max_{beta in (c, d]} -r'(beta) - (beta + R^2) r''(beta)`` on a dense grid."""
    beta = np.linspace(profile.c, profile.d, samples)[1:]
    return float(np.max(-profile.d1(beta) - (beta + big_r**2) * profile.d2(beta)))


def test_paper_fig1_figures(fig1_profile: RepulsiveProfile) -> None:
    radii = [0.5, 0.5, 0.5]
    assert m1(fig1_profile, radii) == pytest.approx(0.0170, abs=1e-4)
    assert gain_bound_single(fig1_profile, radii) == pytest.approx(0.051, abs=3e-4)
    assert gain_bound_single(fig1_profile, radii) == pytest.approx(3 * m1(fig1_profile, radii), rel=1e-15)


@pytest.mark.parametrize(
    "profile",
    [
        RepulsiveProfile(k_r=0.0024665, c=0.3, d=1.0),
        RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        RepulsiveProfile(k_r=0.2, c=0.5, d=3.0),
        RepulsiveProfile(k_r=1.0, c=0.9, d=1.0),
    ],
)
def test_m1_matches_brute_force_over_differing_radii(profile: RepulsiveProfile) -> None:
    radii = np.array([0.1, 0.5, 1.3, 0.5, 0.02])
    per_radius = [brute_force_gap(profile, r) for r in radii]
    assert m1(profile, radii) == pytest.approx(max(per_radius), rel=1e-7)
    for r, want in zip(radii, per_radius):
        assert m1(profile, [r]) == pytest.approx(want, rel=1e-7)
    # the maximum really depends on the radius, so maximising over radii matters
    assert max(per_radius) > min(per_radius) * 1.01
    # the robot radius inflates every obstacle
    inflated = [brute_force_gap(profile, r + 0.2) for r in radii]
    assert m1(profile, radii, robot_radius=0.2) == pytest.approx(max(inflated), rel=1e-7)
    assert gain_bound_single(profile, radii) == pytest.approx(len(radii) * max(per_radius), rel=1e-7)


def test_no_obstacles_bound_is_zero(fig1_profile: RepulsiveProfile) -> None:
    assert m1(fig1_profile, []) == 0.0
    assert gain_bound_single(fig1_profile, np.zeros(0)) == 0.0


@pytest.mark.parametrize("r_a", [0.0, 0.05, 0.3])
def test_m2_and_bound_11_match_brute_force(fig1_profile: RepulsiveProfile, r_a: float) -> None:
    want_m2 = brute_force_gap(fig1_profile, 2 * r_a)  # beta + 4 r_a^2 = beta + (2 r_a)^2
    assert m2(fig1_profile, r_a) == pytest.approx(want_m2, rel=1e-7)
    degrees = [2, 3, 1, 2]  # N = 4
    want = 2 * want_m2 * 4 * 3 / 8
    assert gain_bound_formation(fig1_profile, r_a, degrees) == pytest.approx(want, rel=1e-7)


def _single_obstacle_grid(radius: float, profile: RepulsiveProfile) -> np.ndarray:
    """A dense polar grid covering the bridge zone ``c < beta < d`` of one obstacle at the origin."""
    beta = np.linspace(profile.c, profile.d, 4001)
    rho = np.sqrt(beta + radius**2)
    theta = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    pts = rho[:, None, None] * np.stack([np.cos(theta), np.sin(theta)], axis=-1)[None]
    return pts.reshape(-1, 2)


@pytest.mark.parametrize("radius", [0.5, 0.1, 1.2])
def test_bound_residual_single_obstacle(fig1_profile: RepulsiveProfile, radius: float) -> None:
    """(6) with M = 1 is tight: trace Hess phi >= 0 at k_a = m1 (1 + eps), negative somewhere at m1 (1 - eps)."""
    center = np.zeros((1, 2))
    bound = gain_bound_single(fig1_profile, [radius])
    grid = np.concatenate(
        [_single_obstacle_grid(radius, fig1_profile), np.random.default_rng(0).uniform(-3, 3, (20000, 2))]
    )
    grid = grid[nav.obstacle_betas(grid, center, [radius])[:, 0] > 0]
    eps = 1e-3
    above = nav.trace_hess_phi(grid, bound * (1 + eps), center, [radius], fig1_profile)
    below = nav.trace_hess_phi(grid, bound * (1 - eps), center, [radius], fig1_profile)
    assert float(above.min()) >= 0.0
    assert float(below.min()) < 0.0
    # the minimum of trace Hess phi is exactly 4 (k_a - m1)
    assert float(above.min()) == pytest.approx(4 * bound * eps, rel=1e-3)


def test_bound_11_residual_two_robots(fig1_profile: RepulsiveProfile) -> None:
    """N = 2 (one edge): trace Hess phi = 8 k_f - 16 gap(beta), so (11) is tight there too."""
    r_a = 0.05
    bound = gain_bound_formation(fig1_profile, r_a, [1, 1])
    sensing = float(fig1_profile.zone_radius(2 * r_a))
    beta = np.linspace(fig1_profile.c, fig1_profile.d, 20001)
    dist = np.sqrt(beta + 4 * r_a**2)
    q = np.zeros((beta.size, 2, 2))
    q[:, 1, 0] = dist
    eps = 1e-3
    for factor, sign in ((1 + eps, 1), (1 - eps, -1)):
        trace = fm.trace_hess_phi(q, [1, 1], bound * factor, fig1_profile, r_a, sensing)
        assert np.sign(float(trace.min())) == sign


@pytest.mark.parametrize("bad", [[0, 0, 0], []])
def test_bound_11_rejects_empty_graph(fig1_profile: RepulsiveProfile, bad: list[int]) -> None:
    with pytest.raises(ValueError, match="degrees"):
        gain_bound_formation(fig1_profile, 0.05, bad)


def test_negative_robot_radius_rejected(fig1_profile: RepulsiveProfile) -> None:
    with pytest.raises(ValueError, match="robot_radius"):
        m2(fig1_profile, -0.1)
    with pytest.raises(ValueError, match="robot_radius"):
        m1(fig1_profile, [0.5], robot_radius=-0.1)


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 1.0, 1e3, 1e6])
def test_m1_is_scale_robust(scale: float) -> None:
    """The exact maximisation works at any length scale (paper-fig2 has d ~ 1e-5): compare to brute force."""
    prof = RepulsiveProfile(k_r=0.01 * scale**2, c=0.3 * scale, d=1.0 * scale)
    radius = 0.5 * np.sqrt(scale)
    assert m1(prof, [radius]) == pytest.approx(brute_force_gap(prof, radius), rel=1e-8)
    # the gap is scale invariant under (k_r, c, d, R^2) -> (s^2 k_r, s c, s d, s R^2)
    assert m1(prof, [radius]) == pytest.approx(m1(RepulsiveProfile(0.01, 0.3, 1.0), [0.5]), rel=1e-9)
