"""Trapped fractions: exact interval, seeded free starts, and agreement with a stiff reference solver."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.stats import binomtest

from rantzer_envs.audit.basins import clopper_pearson, estimate_basins, sample_free_starts
from rantzer_envs.core import navigation as ncore
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.scenes import gap_trap


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (160, 1000), (1, 1)])
def test_clopper_pearson_matches_scipy(k, n):
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    np.testing.assert_allclose(clopper_pearson(k, n), (ref.low, ref.high), rtol=1e-9, atol=1e-12)


def test_starts_are_free_inside_the_arena_and_seeded():
    scene = gap_trap()
    a = sample_free_starts(scene, 500, np.random.default_rng(3))
    b = sample_free_starts(scene, 500, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (500, 2)
    assert np.all(scene.betas(a) > 0)
    lo, hi = np.asarray(scene.arena[0]), np.asarray(scene.arena[1])
    assert np.all((a >= lo) & (a <= hi))


def reference_trapped(scene, k_a: float, start: np.ndarray) -> bool:
    """LSODA on ``q' = -grad phi / max(1, |grad phi|)`` (the flow's paths, without its steps or its stall test).

    Stops at the goal (trapped = False) or where the speed falls below 1e-7 (trapped = True); steps are
    at most 0.2 long so the solver never steps into an obstacle.
    """
    args = (scene.centers, scene.radii, scene.repulsion, scene.robot_radius)
    goal = np.asarray(scene.goal)

    def rhs(_t, q):
        g = ncore.grad_phi(q, goal, k_a, *args)
        return -g / max(1.0, float(np.linalg.norm(g)))

    def arrived(_t, q):
        return float(np.linalg.norm(q - goal)) - 0.05

    def stopped(t, q):
        return float(np.linalg.norm(rhs(t, q))) - 1e-7

    arrived.terminal = True  # type: ignore[attr-defined]
    stopped.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(
        rhs,
        (0.0, 500.0),
        start,
        method="LSODA",
        events=(arrived, stopped),
        rtol=1e-8,
        atol=1e-10,
        max_step=0.2,
    )
    assert np.all(np.isfinite(sol.y)), "reference left free space"
    assert sol.t_events[0].size or sol.t_events[1].size, "reference did not settle"
    return not sol.t_events[0].size


@pytest.mark.slow
def test_gap_trap_fraction_agrees_with_lsoda_reference():
    scene = gap_trap()
    k_a = 2 * gain_bound_single(scene.repulsion, scene.radii)
    est = estimate_basins(scene, k_a, 4000, seed=0)
    lo, hi = est.ci
    assert lo <= est.fraction <= hi
    assert 0.10 < est.fraction < 0.25  # docs/theory.md, "The gap trap": about 16% of the box
    assert est.stalled == est.trapped.sum()  # trapped starts sit at the minimum, none run out of steps
    rng = np.random.default_rng(1)
    sub = rng.choice(est.samples, size=48, replace=False)
    # enrich the subsample with trapped starts so the comparison is not decided by the easy ones
    sub_trapped = rng.choice(np.flatnonzero(est.trapped), size=12, replace=False)
    idx = np.concatenate([sub, sub_trapped])
    reference = np.array([reference_trapped(scene, k_a, est.starts[i]) for i in idx])
    assert np.mean(reference == est.trapped[idx]) >= 58 / 60
    ref_fraction = float(np.mean(reference[:48]))
    ref_lo, ref_hi = clopper_pearson(int(np.sum(reference[:48])), 48)
    assert ref_lo <= est.fraction <= ref_hi
    assert lo <= ref_fraction + 0.12 and ref_fraction - 0.12 <= hi  # the uniform subsample's own spread


def test_basin_input_validation():
    with pytest.raises(ValueError, match="basins"):
        estimate_basins(gap_trap(), 0.3, 0)
    with pytest.raises(ValueError, match="k_a"):
        estimate_basins(gap_trap(), -0.3, 10)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [26, 30])
def test_nothing_is_trapped_just_above_the_safe_gain(seed):
    """These scenes have starts that slow down next to a saddle; the second pass must release them."""
    from rantzer_envs.audit import safe_gain
    from rantzer_envs.scenes import random_scene

    scene = random_scene(np.random.default_rng(seed), num_obstacles=8)
    est = estimate_basins(scene, 1.02 * safe_gain(scene), 3000, seed=seed)
    assert est.fraction == 0.0


@pytest.mark.slow
def test_paper_fig1_trapped_fraction_jumps_at_the_safe_gain():
    """Measured: 22% trapped at 0.98 x safe gain, none at 1.02 x (3000 starts)."""
    from rantzer_envs.audit import safe_gain
    from rantzer_envs.scenes import paper_fig1

    scene = paper_fig1()
    sup = safe_gain(scene)
    below = estimate_basins(scene, 0.98 * sup, 1500, seed=0)
    above = estimate_basins(scene, 1.02 * sup, 1500, seed=0)
    assert below.ci[0] > 0.1
    assert above.fraction == 0.0
