"""The repulsive profile r(beta) with its quintic bridge (docs/theory.md, "The repulsive profile"), tested by its
defining properties."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from rantzer_envs.core.profile import RepulsiveProfile

BETA, C, D, K_R = sp.symbols("beta c d k_r", positive=True)

#: The closed form (docs/theory.md, "The repulsive profile") of the quintic bridge.
PI_CLOSED = (
    -K_R
    * (D - BETA) ** 3
    * (
        (10 * C**2 - 5 * C * D + D**2) * BETA**2
        - (24 * C**3 - 15 * C**2 * D + 3 * C * D**2) * BETA
        + 15 * C**4
        - 12 * C**3 * D
        + 3 * C**2 * D**2
    )
    / (C**3 * (C - D) ** 5)
)

params = st.tuples(
    st.floats(1e-4, 10.0),  # k_r
    st.floats(0.05, 20.0),  # d
    st.floats(1.0 / 6.0, 0.95),  # c / d
)


def _profile(p: tuple[float, float, float]) -> RepulsiveProfile:
    k_r, d, ratio = p
    return RepulsiveProfile(k_r=k_r, c=max(ratio, 1.0 / 6.0) * d, d=d)


@given(params)
def test_bridge_matches_closed_form(p: tuple[float, float, float]) -> None:
    prof = _profile(p)
    subs = {K_R: prof.k_r, C: prof.c, D: prof.d}
    funcs = [sp.lambdify(BETA, sp.diff(PI_CLOSED, BETA, n).subs(subs), "numpy") for n in range(3)]
    beta = np.linspace(prof.c, prof.d, 41)[1:-1]
    for order, f in enumerate(funcs):
        expected = np.asarray(f(beta), dtype=float)
        scale = prof.k_r / prof.c ** (order + 1)
        np.testing.assert_allclose(prof.evaluate(beta, order), expected, rtol=1e-8, atol=1e-10 * scale)


def test_closed_form_meets_the_six_conditions() -> None:
    """The closed form itself is the C^2 quintic: residuals of the six conditions vanish symbolically."""
    at_c = [sp.diff(PI_CLOSED, BETA, n).subs(BETA, C) for n in range(3)]
    inner = [K_R / C, -K_R / C**2, 2 * K_R / C**3]
    for got, want in zip(at_c, inner):
        assert sp.simplify(got - want) == 0
    for n in range(3):
        assert sp.simplify(sp.diff(PI_CLOSED, BETA, n).subs(BETA, D)) == 0
    assert sp.degree(sp.numer(sp.together(PI_CLOSED)), BETA) == 5


@given(params)
def test_c2_at_c_and_d_by_one_sided_limits(p: tuple[float, float, float]) -> None:
    prof = _profile(p)
    for knot in (prof.c, prof.d):
        for order in range(3):
            scale = prof.k_r / prof.c ** (order + 1)
            e = 1e-6 * min(prof.c, prof.d - prof.c)
            # one-sided limits by Richardson extrapolation, 2 f(x +- e) - f(x +- 2e), error O(e^2)
            left = 2 * float(prof.evaluate(knot - e, order)) - float(prof.evaluate(knot - 2 * e, order))
            right = 2 * float(prof.evaluate(knot + e, order)) - float(prof.evaluate(knot + 2 * e, order))
            assert abs(left - right) <= 1e-6 * scale, (knot, order, left, right)
    # values at the knots themselves: the k_r/beta branch at c, zero at d
    assert float(prof.value(prof.c)) == pytest.approx(prof.k_r / prof.c, rel=1e-12)
    assert float(prof.value(prof.d)) == 0.0


def test_c2_knot_values_explicit(fig1_profile: RepulsiveProfile) -> None:
    prof = fig1_profile
    eps = 1e-9
    c, d, k = prof.c, prof.d, prof.k_r
    expected_c = (k / c, -k / c**2, 2 * k / c**3)
    for order, want in enumerate(expected_c):
        assert float(prof.evaluate(c - eps, order)) == pytest.approx(want, rel=1e-6)
        assert float(prof.evaluate(c + eps, order)) == pytest.approx(want, rel=1e-6)
        assert abs(float(prof.evaluate(d - eps, order))) < 1e-6 * abs(want)
        assert float(prof.evaluate(d + eps, order)) == 0.0


@given(params)
def test_strictly_decreasing_on_0_d(p: tuple[float, float, float]) -> None:
    prof = _profile(p)
    beta = np.concatenate([np.geomspace(prof.d * 1e-6, prof.c, 200), np.linspace(prof.c, prof.d, 2001)[1:-1]])
    r = prof.value(beta)
    assert np.all(np.diff(r) < 0)
    # r' < 0 everywhere on (0, d) except the tangency of the threshold ratio (pi'(3d/8) = 0 at c/d = 1/6)
    slope = prof.d1(beta)
    assert np.all(slope <= 1e-12 * prof.k_r / prof.c**2)
    if prof.c / prof.d > 1.0 / 6.0 + 1e-3:
        assert np.all(slope < 0)


@pytest.mark.parametrize("ratio", [0.05, 0.1, 0.16, 1.0 / 6.0 * (1 - 1e-6)])
def test_ratio_below_one_sixth_rejected(ratio: float) -> None:
    with pytest.raises(ValueError, match=r"repulsion\.c=.*1/6"):
        RepulsiveProfile(k_r=0.01, c=ratio * 2.0, d=2.0)


def test_monotonicity_threshold_is_one_sixth_numerically() -> None:
    """Just below 1/6 the bridge increases somewhere; at and just above it does not."""
    d = 1.0
    k_r = 0.01
    for ratio, increases in ((1.0 / 6.0 - 1e-3, True), (1.0 / 6.0 + 1e-3, False), (0.3, False)):
        c = ratio * d
        beta = np.linspace(c, d, 200001)[1:-1]
        slope = np.asarray(sp.lambdify(BETA, sp.diff(PI_CLOSED, BETA).subs({K_R: k_r, C: c, D: d}), "numpy")(beta))
        assert bool(np.any(slope > 0)) is increases, ratio


def test_monotonicity_threshold_is_one_sixth_symbolically() -> None:
    """pi' = k_r (d-beta)^2 Q(beta) / (c^3 (c-d)^5); Q > 0 on (c, d) iff c/d >= 1/6 (with d = 1, c = s)."""
    s = sp.symbols("s", positive=True)
    dpi = sp.factor(sp.diff(PI_CLOSED, BETA).subs({D: 1, C: s, K_R: 1}))
    quad = sp.factor(dpi * s**3 * (s - 1) ** 5 / (1 - BETA) ** 2)
    assert sp.degree(quad, BETA) == 2
    disc = sp.factor(sp.discriminant(quad, BETA))
    assert sp.simplify(disc - 4 * (s - 1) ** 3 * (6 * s - 1) * (9 * s**2 - 4 * s + 1)) == 0
    # in (0, 1) the discriminant changes sign exactly at s = 1/6
    roots = [rt for rt in sp.real_roots(sp.Poly(sp.expand(disc), s)) if 0 < rt < 1]
    assert roots == [sp.Rational(1, 6)]
    lead = sp.Poly(quad, BETA).LC()
    for sample in (sp.Rational(1, 5), sp.Rational(1, 2), sp.Rational(9, 10)):
        assert disc.subs(s, sample) < 0 and lead.subs(s, sample) > 0  # no real root, Q > 0
    # below 1/6 both roots of Q lie inside (c, d) = (s, 1): pi increases between them
    sample = sp.Rational(1, 10)
    inside = [rt for rt in sp.real_roots(sp.Poly(quad.subs(s, sample), BETA)) if sample < rt < 1]
    assert len(inside) == 2


def test_quartic_bridge_is_infeasible() -> None:
    """The erratum of docs/theory.md, "The repulsive profile": a quartic meeting 3 conditions at d and 2 at c
    misses pi''(c) by a nonzero residual."""
    coeffs = sp.symbols("a0:5")
    quartic = sum(a * BETA**i for i, a in enumerate(coeffs))
    conditions = [sp.diff(quartic, BETA, n).subs(BETA, D) for n in range(3)]
    conditions += [quartic.subs(BETA, C) - K_R / C, sp.diff(quartic, BETA).subs(BETA, C) + K_R / C**2]
    solution = sp.solve(conditions, coeffs, dict=True)
    assert len(solution) == 1
    pi4 = quartic.subs(solution[0])
    residual = sp.diff(pi4, BETA, 2).subs(BETA, C) - 2 * K_R / C**3
    expected = -2 * K_R * (10 * C**2 - 5 * C * D + D**2) / (C**3 * (C - D) ** 2)
    assert sp.simplify(residual - expected) == 0
    quad = 10 * C**2 - 5 * C * D + D**2
    assert sp.discriminant(quad, C) == -15 * D**2  # negative: no real root, the residual never vanishes
    x = sp.symbols("x", real=True)
    assert sp.solve(10 * x**2 - 5 * x + 1, x) == []


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"k_r": 0.0, "c": 0.3, "d": 1.0}, "k_r"),
        ({"k_r": -1.0, "c": 0.3, "d": 1.0}, "k_r"),
        ({"k_r": float("nan"), "c": 0.3, "d": 1.0}, "k_r"),
        ({"k_r": "1", "c": 0.3, "d": 1.0}, "k_r"),
        ({"k_r": True, "c": 0.3, "d": 1.0}, "k_r"),
        ({"k_r": 0.01, "c": 0.0, "d": 1.0}, "c"),
        ({"k_r": 0.01, "c": -0.3, "d": 1.0}, "c"),
        ({"k_r": 0.01, "c": float("inf"), "d": 1.0}, "c"),
        ({"k_r": 0.01, "c": 0.3, "d": 0.3}, "d"),
        ({"k_r": 0.01, "c": 0.3, "d": 0.2}, "d"),
        ({"k_r": 0.01, "c": 0.3, "d": None}, "d"),
    ],
)
def test_validation_names_the_parameter(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=rf"repulsion\.{field}="):
        RepulsiveProfile(**kwargs)  # type: ignore[arg-type]


def test_integer_parameters_accepted() -> None:
    prof = RepulsiveProfile(k_r=np.int64(1), c=1, d=np.float32(2.0))  # type: ignore[arg-type]
    assert isinstance(prof.k_r, float) and prof.c == 1.0 and prof.d == 2.0


def test_no_overflow_near_zero_and_far_away(fig1_profile: RepulsiveProfile) -> None:
    beta = np.array([1e-300, 5e-324, 1e-200, 1e-100, 1e-30, 1e150, 1e300, np.inf])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = [fig1_profile.evaluate(beta, order) for order in range(3)]
    for order, values in enumerate(out):
        assert np.all(np.isfinite(values)), (order, values)
    assert np.all(out[0][:5] > 0) and np.all(out[1][:5] < 0) and np.all(out[2][:5] > 0)
    assert np.all(out[0][5:] == 0.0)
    # the value stays monotone toward beta -> 0+
    assert np.all(np.diff(fig1_profile.value(np.array([1e-30, 1e-100, 1e-200, 1e-300]))) >= 0)


def test_inside_gives_inf(fig1_profile: RepulsiveProfile) -> None:
    beta = np.array([0.0, -1e-12, -0.5])
    assert np.all(fig1_profile.value(beta) == np.inf)
    assert np.all(np.isnan(fig1_profile.d1(beta))) and np.all(np.isnan(fig1_profile.d2(beta)))


def test_vectorised_shape_and_order_validation(fig1_profile: RepulsiveProfile) -> None:
    beta = np.linspace(0.01, 1.5, 24).reshape(2, 3, 4)
    for order in range(3):
        assert fig1_profile.evaluate(beta, order).shape == (2, 3, 4)
    assert fig1_profile.value(0.5).shape == ()
    with pytest.raises(ValueError, match="order"):
        fig1_profile.evaluate(beta, 3)
