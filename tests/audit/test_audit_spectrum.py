"""The trap-gain spectrum: gap-trap against its closed form and an independent bisection.

The closed form is that of docs/theory.md, "The gap trap".
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize, minimize_scalar

from rantzer_envs.audit import safe_gain, zones_disjoint
from rantzer_envs.audit.spectrum import overlapping_pairs, sample_alignment_curve, trap_spectrum
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, Obstacle, gap_trap, paper_fig1, paper_fig1_narrow, random_scene


def closed_form_k_star(scene) -> float:
    """``K* = max_{y>0} -2 y r'(beta_0 + y^2) / (y + D)`` for obstacles at (+-a, 0), goal (0, -D).

    See docs/theory.md, "The gap trap".
    """
    a = abs(float(scene.centers[0, 0]))
    beta0 = a**2 - float(scene.inflated_radii[0]) ** 2
    depth = -float(scene.goal[1])

    def neg(y: float) -> float:
        return float(2 * y * scene.repulsion.d1(beta0 + y * y) / (y + depth))

    ys = np.geomspace(1e-5, 2.0, 20001)
    best = ys[np.argmin([neg(y) for y in ys])]
    res = minimize_scalar(neg, bounds=(best / 1.01, best * 1.01), method="bounded", options={"xatol": 1e-12})
    return -float(res.fun)


def has_spurious_minimum(scene, k_a: float) -> bool:
    """Independent trap test: scipy's BFGS on the core's phi from seeds above the gap."""
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)

    def f(p):
        return float(ncore.phi(p, scene.goal, k_a, *args))

    def jac(p):
        return ncore.grad_phi(p, scene.goal, k_a, *args)

    for y0 in (0.02, 0.05, 0.1, 0.3, 0.8):
        res = minimize(f, np.array([0.0, y0]), jac=jac, method="BFGS", options={"gtol": 1e-10})
        if np.isfinite(res.fun) and np.linalg.norm(res.x - np.asarray(scene.goal)) > 0.1:
            return True
    return False


def test_gap_trap_safe_gain_matches_closed_form_and_bisection():
    scene = gap_trap()
    value = safe_gain(scene)
    k_star = closed_form_k_star(scene)
    assert value == pytest.approx(k_star, rel=0.02)
    assert value == pytest.approx(k_star, rel=1e-4)  # measured: 6e-8
    lo, hi = 0.5 * k_star, 2.0 * k_star
    assert has_spurious_minimum(scene, lo) and not has_spurious_minimum(scene, hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if has_spurious_minimum(scene, mid) else (lo, mid)
    assert value == pytest.approx(0.5 * (lo + hi), rel=0.02)


def test_gap_trap_safe_gain_beats_the_paper_bound():
    scene = gap_trap()
    assert safe_gain(scene) > 10 * gain_bound_single(scene.repulsion, scene.radii)


def test_folds_are_folds():
    """Just below each fold phi_k has a strict minimum there; just above, descent from it leaves."""
    scene = paper_fig1()
    spec = trap_spectrum(scene)
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    k = spec.sup
    q = spec.fold_points[np.argmax(spec.folds)]
    g = ncore.grad_phi(q, scene.goal, k * (1 - 1e-6), *args)
    assert np.linalg.norm(g) < 1e-6
    assert np.linalg.eigvalsh(ncore.hess_phi(q, scene.goal, k * (1 - 1e-6), *args))[0] > -1e-9

    def f(p):
        return float(ncore.phi(p, scene.goal, 1.05 * k, *args))

    res = minimize(f, q, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000})
    assert np.linalg.norm(res.x - q) > 0.05


def test_paper_fig1_spectrum_brackets_theory_7():
    assert 0.02 < safe_gain(paper_fig1()) < 0.2
    narrow = paper_fig1_narrow()
    assert safe_gain(narrow) > 10 * gain_bound_single(narrow.repulsion, narrow.radii)


def test_grid_sample_is_a_lower_bound_of_sup():
    for scene in (gap_trap(), paper_fig1(), paper_fig1_narrow()):
        spec = trap_spectrum(scene)
        pd = spec.sample.positive_definite
        assert pd.any()
        assert np.max(spec.sample.gains[pd]) <= spec.sup * (1 + 1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_disjoint_scenes_have_empty_spectrum_numerically(seed):
    scene = random_scene(np.random.default_rng(seed), disjoint_zones=True)
    assert zones_disjoint(scene) and not overlapping_pairs(scene)
    assert safe_gain(scene) == 0.0
    sample = sample_alignment_curve(scene, full=True)  # every zone, not only overlaps
    assert sample.points.shape[0] > 0  # Gamma is there (the rays behind obstacles) ...
    assert not sample.positive_definite.any()  # ... but holds no strict minimum
    assert trap_spectrum(scene, full=True).sup == 0.0


def test_zones_disjoint_detects_overlap():
    assert not zones_disjoint(gap_trap())
    assert not zones_disjoint(paper_fig1())


def two_discs(a: float, radius: float, depth: float, robot_radius: float = 0.0) -> NavScene:
    return NavScene(
        goal=(0.0, -depth),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle((-a, 0.0), radius - robot_radius), Obstacle((a, 0.0), radius - robot_radius)),
        robot_radius=robot_radius,
        arena=((-3.0, -depth - 1.0), (3.0, 3.0)),
    )


@pytest.mark.parametrize(
    ("a", "radius", "depth", "robot_radius"),
    [(0.6, 0.5999, 2.0, 0.0), (0.6, 0.55, 2.0, 0.0), (0.6, 0.45, 2.0, 0.0), (1.0, 0.98, 2.5, 0.1)],
)
def test_symmetric_gaps_match_closed_form(a, radius, depth, robot_radius):
    """Gaps from 2e-4 to 0.3, with and without a robot radius (measured: within 3e-6)."""
    scene = two_discs(a, radius, depth, robot_radius)
    assert safe_gain(scene) == pytest.approx(closed_form_k_star(scene), rel=1e-4)


def test_asymmetric_gap_against_multistart_minimisation():
    """No symmetry, no closed form: BFGS from a grid of starts finds a spurious minimum just below
    sup T and none just above it."""
    scene = NavScene(
        goal=(0.5, -2.2),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle((-0.6, 0.0), 0.58), Obstacle((0.65, 0.1), 0.62)),
        arena=((-3.0, -3.0), (3.0, 3.0)),
    )
    sup = safe_gain(scene)
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)

    def spurious_count(k_a: float) -> int:
        found = 0
        for x in np.linspace(-0.6, 0.7, 18):
            for y in np.linspace(-0.3, 1.0, 18):
                p = np.array([x, y])
                if np.any(scene.betas(p) <= 0):
                    continue
                res = minimize(
                    lambda z: float(ncore.phi(z, scene.goal, k_a, *args)),
                    p,
                    jac=lambda z: ncore.grad_phi(z, scene.goal, k_a, *args),
                    method="BFGS",
                    options={"gtol": 1e-9},
                )
                away = np.linalg.norm(res.x - np.asarray(scene.goal)) > 0.1
                if np.isfinite(res.fun) and away:
                    stationary = np.linalg.norm(ncore.grad_phi(res.x, scene.goal, k_a, *args)) < 1e-6
                    convex = np.linalg.eigvalsh(ncore.hess_phi(res.x, scene.goal, k_a, *args))[0] > 0
                    found += int(stationary and convex)
        return found

    assert spurious_count(0.97 * sup) > 0
    assert spurious_count(1.03 * sup) == 0
