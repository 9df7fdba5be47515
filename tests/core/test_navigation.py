"""Single-robot potential phi = a + r_S (docs/theory.md, "The model" and "Derivatives and traces"): derivatives by
central differences and sympy."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, given
from hypothesis import strategies as st

from rantzer_envs.core import navigation as nav
from rantzer_envs.core.profile import RepulsiveProfile

PROFILES = (
    RepulsiveProfile(k_r=0.0024665, c=0.3, d=1.0),
    RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
    RepulsiveProfile(k_r=0.5, c=0.2, d=0.6),
)
#: several obstacle layouts: (centres (M, 2), radii (M,))
LAYOUTS = (
    (np.array([[-1.1, 0.0], [0.0, 0.0], [1.1, 0.0]]), np.array([0.5, 0.5, 0.5])),
    (np.array([[-0.6, 0.0], [0.6, 0.0]]), np.array([0.595, 0.595])),
    (np.array([[1.0, 1.0], [-1.5, 0.5], [0.3, -1.2], [2.2, -0.4]]), np.array([0.4, 0.7, 0.3, 0.25])),
)
GOAL = np.array([0.3, 2.7])


def numeric_gradient(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Central differences of a scalar or array-valued ``f`` along each coordinate of ``q`` (last axis)."""
    cols = []
    for i in range(q.size):
        e = np.zeros_like(q)
        e.flat[i] = h
        cols.append((np.asarray(f(q + e)) - np.asarray(f(q - e))) / (2 * h))
    return np.stack(cols, axis=-1)


case = st.tuples(
    st.integers(0, len(LAYOUTS) - 1),
    st.integers(0, len(PROFILES) - 1),
    st.sampled_from([0.0, 0.05, 0.15]),  # robot radius
    st.floats(0.01, 3.0),  # k_a
    st.floats(-3.0, 3.0),
    st.floats(-2.5, 2.5),
)


def _unpack(c: tuple[int, int, float, float, float, float]):  # type: ignore[no-untyped-def]
    li, pi, rr, k_a, x, y = c
    centers, radii = LAYOUTS[li]
    q = np.array([x, y])
    beta = nav.obstacle_betas(q, centers, radii, rr)
    assume(bool(np.all(beta > 0.03)))
    return q, centers, radii, PROFILES[pi], rr, k_a


@given(case)
def test_grad_matches_central_differences(c: tuple[int, int, float, float, float, float]) -> None:
    q, centers, radii, prof, rr, k_a = _unpack(c)
    g = nav.grad_phi(q, GOAL, k_a, centers, radii, prof, rr)
    num = numeric_gradient(lambda p: nav.phi(p, GOAL, k_a, centers, radii, prof, rr), q)
    np.testing.assert_allclose(g, num, rtol=1e-6, atol=1e-7 * (1 + np.abs(g).max()))
    # the repulsive part alone, too
    gr = nav.repulsive_gradient(q, centers, radii, prof, rr)
    numr = numeric_gradient(lambda p: nav.repulsive_potential(p, centers, radii, prof, rr), q)
    np.testing.assert_allclose(gr, numr, rtol=1e-6, atol=1e-7 * (1 + np.abs(gr).max()))


@given(case)
def test_hessian_and_trace_match_central_differences(c: tuple[int, int, float, float, float, float]) -> None:
    q, centers, radii, prof, rr, k_a = _unpack(c)
    hess = nav.hess_phi(q, GOAL, k_a, centers, radii, prof, rr)
    num = numeric_gradient(lambda p: nav.grad_phi(p, GOAL, k_a, centers, radii, prof, rr), q)
    scale = 1 + np.abs(hess).max()
    np.testing.assert_allclose(hess, num, rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(hess, hess.T, atol=1e-12 * scale)
    trace = nav.trace_hess_phi(q, k_a, centers, radii, prof, rr)
    assert float(trace) == pytest.approx(float(np.trace(num)), rel=1e-5, abs=1e-6 * scale)


def _symbolic_laplacian_terms() -> tuple[sp.Expr, sp.Expr, tuple[sp.Symbol, ...]]:
    x, y, ox, oy, big_r, gx, gy, k_a, k_r, c, d = sp.symbols("x y o_x o_y R g_x g_y k_a k_r c d", real=True)
    beta = (x - ox) ** 2 + (y - oy) ** 2 - big_r**2
    attract = k_a * ((x - gx) ** 2 + (y - gy) ** 2)
    b = sp.symbols("b")
    closed = (
        -k_r
        * (d - b) ** 3
        * ((10 * c**2 - 5 * c * d + d**2) * b**2 - (24 * c**3 - 15 * c**2 * d + 3 * c * d**2) * b
           + 15 * c**4 - 12 * c**3 * d + 3 * c**2 * d**2)
        / (c**3 * (c - d) ** 5)
    )  # fmt: skip
    inner = attract + k_r / beta
    bridge = attract + closed.subs(b, beta)
    lap_inner = sp.diff(inner, x, 2) + sp.diff(inner, y, 2)
    lap_bridge = sp.diff(bridge, x, 2) + sp.diff(bridge, y, 2)
    return lap_inner, lap_bridge, (x, y, ox, oy, big_r, gx, gy, k_a, k_r, c, d)


def test_trace_on_inner_branch_matches_sympy_and_corrects_paper() -> None:
    lap_inner, _, syms = _symbolic_laplacian_terms()
    x, y, ox, oy, big_r, _gx, _gy, k_a, k_r, _c, _d = syms
    beta = (x - ox) ** 2 + (y - oy) ** 2 - big_r**2
    theory = 4 * k_a + 4 * k_r / beta**2 + 8 * k_r * big_r**2 / beta**3
    paper = 4 * k_a + 4 * k_r / beta**2 + 8 * k_r * big_r**2 / beta**4
    assert sp.simplify(lap_inner - theory) == 0
    assert sp.simplify(lap_inner - paper) != 0


@pytest.mark.parametrize("robot_radius", [0.0, 0.1])
@pytest.mark.parametrize("branch", ["inner", "bridge"])
def test_trace_matches_sympy_laplacian_numerically(robot_radius: float, branch: str) -> None:
    lap_inner, lap_bridge, syms = _symbolic_laplacian_terms()
    prof = PROFILES[0]
    center, radius, k_a = np.array([0.4, -0.2]), 0.5, 0.07
    big_r = radius + robot_radius
    lo, hi = (0.01, prof.c) if branch == "inner" else (prof.c, prof.d)
    expr = lap_inner if branch == "inner" else lap_bridge
    f = sp.lambdify(syms, expr, "numpy")
    rng = np.random.default_rng(3)
    for beta in np.linspace(lo, hi, 9)[1:-1]:
        angle = rng.uniform(0, 2 * np.pi)
        q = center + np.sqrt(beta + big_r**2) * np.array([np.cos(angle), np.sin(angle)])
        got = nav.trace_hess_phi(q, k_a, center[None], [radius], prof, robot_radius)
        want = f(q[0], q[1], center[0], center[1], big_r, *GOAL, k_a, prof.k_r, prof.c, prof.d)
        assert float(got) == pytest.approx(float(want), rel=1e-9), beta


@pytest.mark.parametrize("shape", [(2,), (5, 2), (3, 4, 2)])
def test_vectorised_shapes_and_no_mutation(shape: tuple[int, ...]) -> None:
    centers, radii = LAYOUTS[2]
    prof = PROFILES[1]
    rng = np.random.default_rng(0)
    q = rng.uniform(-3, 3, size=shape)
    lead = shape[:-1]
    arrays = [q, centers, radii, GOAL]
    copies = [a.copy() for a in arrays]
    frozen = [a.copy() for a in arrays]
    for a in frozen:
        a.setflags(write=False)  # any in-place write raises
    qf, cf, rf, gf = frozen
    out_phi = nav.phi(qf, gf, 0.3, cf, rf, prof, 0.05)
    out_grad = nav.grad_phi(qf, gf, 0.3, cf, rf, prof, 0.05)
    out_hess = nav.hess_phi(qf, gf, 0.3, cf, rf, prof, 0.05)
    out_trace = nav.trace_hess_phi(qf, 0.3, cf, rf, prof, 0.05)
    assert out_phi.shape == lead
    assert out_grad.shape == shape
    assert out_hess.shape == (*lead, 2, 2)
    assert out_trace.shape == lead
    assert nav.obstacle_betas(qf, cf, rf, 0.05).shape == (*lead, len(rf))
    for a, b in zip(arrays, copies):
        np.testing.assert_array_equal(a, b)
    # each entry equals the single-point evaluation
    flat = q.reshape(-1, 2)
    for k, p in enumerate(flat):
        idx = np.unravel_index(k, lead) if lead else ()
        with np.errstate(all="ignore"):
            single = nav.phi(p, GOAL, 0.3, centers, radii, prof, 0.05)
            np.testing.assert_array_equal(out_phi[idx], single)
            np.testing.assert_array_equal(out_grad[idx], nav.grad_phi(p, GOAL, 0.3, centers, radii, prof, 0.05))
            np.testing.assert_array_equal(out_hess[idx], nav.hess_phi(p, GOAL, 0.3, centers, radii, prof, 0.05))


def test_phi_is_inf_inside_and_on_an_obstacle() -> None:
    centers, radii = LAYOUTS[0]
    prof = PROFILES[0]
    q = np.array([[0.0, 0.0], [0.2, 0.3], [1.1, 0.49], [0.5, 0.0], [-1.1, -0.45]])
    values = nav.phi(q, GOAL, 0.1, centers, radii, prof)
    assert np.all(values == np.inf)
    # a disc robot is blocked earlier: q outside the obstacle but within robot_radius of it
    near = np.array([0.55, 0.0])
    assert np.isfinite(nav.phi(near, GOAL, 0.1, centers, radii, prof))
    assert nav.phi(near, GOAL, 0.1, centers, radii, prof, robot_radius=0.1) == np.inf


def test_finite_without_warnings_near_the_boundary() -> None:
    centers, radii = LAYOUTS[0]
    prof = PROFILES[0]
    gaps = np.array([1e-15, 1e-12, 1e-9, 1e-6])
    q = np.stack([centers[1, 0] + radii[1] + gaps, np.zeros_like(gaps)], axis=-1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        outs = [
            nav.phi(q, GOAL, 0.1, centers, radii, prof),
            nav.grad_phi(q, GOAL, 0.1, centers, radii, prof),
            nav.hess_phi(q, GOAL, 0.1, centers, radii, prof),
            nav.trace_hess_phi(q, 0.1, centers, radii, prof),
        ]
    for out in outs:
        assert np.all(np.isfinite(out))
    # the repulsion pushes away from the obstacle (+x), harder the closer
    grad_x = outs[1][:, 0]
    assert np.all(grad_x < 0) and np.all(np.diff(grad_x) > 0)


def test_no_obstacles_is_pure_attraction() -> None:
    q = np.array([[1.0, 2.0], [-0.5, 0.25]])
    empty_c, empty_r = np.zeros((0, 2)), np.zeros(0)
    prof = PROFILES[0]
    np.testing.assert_allclose(nav.phi(q, GOAL, 0.2, empty_c, empty_r, prof), 0.2 * np.sum((q - GOAL) ** 2, -1))
    np.testing.assert_allclose(nav.grad_phi(q, GOAL, 0.2, empty_c, empty_r, prof), 0.4 * (q - GOAL))
    np.testing.assert_allclose(nav.trace_hess_phi(q, 0.2, empty_c, empty_r, prof), 0.8)


def test_mismatched_inputs_rejected() -> None:
    centers, radii = LAYOUTS[0]
    with pytest.raises(ValueError, match="radii"):
        nav.phi([0.0, 3.0], GOAL, 0.1, centers, radii[:2], PROFILES[0])
    with pytest.raises(ValueError, match=r"q has shape \(3,\)"):
        nav.repulsive_gradient([0.0, 3.0, 1.0], centers, radii, PROFILES[0])
