"""Trajectory merging of basin estimates: the same classification as integrating every start on its own."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.audit import safe_gain
from rantzer_envs.audit.basins import estimate_basins
from rantzer_envs.audit.merging import TrackCache
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, Obstacle, gap_trap, paper_fig1, paper_fig1_narrow


def trapping_grid() -> NavScene:
    """Six by six discs (radius 0.5, spacing 1.7, every neighbour's zone overlapping), the goal in a middle cell."""
    obstacles = tuple(Obstacle((i * 1.7, j * 1.7), 0.5) for i in range(6) for j in range(6))
    return NavScene(
        goal=(2.5 * 1.7, 2.5 * 1.7),
        repulsion=RepulsiveProfile(k_r=0.001, c=0.3, d=1.0),
        obstacles=obstacles,
        arena=((-1.7, -1.7), (6 * 1.7, 6 * 1.7)),
        name="grid-6x6",
    )


def case(name: str) -> tuple[NavScene, float]:
    if name == "gap-trap":
        scene = gap_trap()
        return scene, 2 * gain_bound_single(scene.repulsion, scene.radii)
    scene = {"paper-fig1": paper_fig1, "paper-fig1-narrow": paper_fig1_narrow, "grid-6x6": trapping_grid}[name]()
    # just below the safe gain the spurious minima have thin basins next to their saddles (grid: 12 minima)
    return scene, (0.7 if name == "grid-6x6" else 0.98) * safe_gain(scene)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["gap-trap", "paper-fig1", "paper-fig1-narrow", "grid-6x6"])
def test_merged_classification_agrees_with_every_start_on_its_own(name):
    """Measured (2,000 starts): every start classified the same on all four scenes."""
    scene, k_a = case(name)
    exact = estimate_basins(scene, k_a, 2000, seed=0, merge=False)
    merged = estimate_basins(scene, k_a, 2000, seed=0)
    np.testing.assert_array_equal(merged.starts, exact.starts)
    assert exact.trapped.any()  # the comparison includes trapped starts
    assert np.mean(merged.trapped == exact.trapped) >= 0.995
    lo, hi = exact.ci
    assert abs(merged.fraction - exact.fraction) < hi - lo


def test_a_start_on_the_track_of_another_joins_it():
    cache = TrackCache((0.0, 0.0), (10.0, 10.0), 2, max_step=0.2)
    rows = np.array([0, 1])
    # start 0 moves along y = 5 first; start 1 then steps across its track
    assert not cache(rows[:1], np.array([[1.0, 5.0]]), np.array([[1.2, 5.0]])).any()
    joined = cache(rows[1:], np.array([[1.1, 4.9]]), np.array([[1.1, 5.1]]))
    assert joined.tolist() == [True]
    assert cache.roots().tolist() == [0, 0]
    # a start never joins its own track, nor one that ends at itself
    assert not cache(rows[:1], np.array([[1.2, 5.0]]), np.array([[1.0, 5.0]])).any()


def test_merging_can_be_switched_off_and_never_reports_merged():
    scene = gap_trap()
    k_a = 2 * gain_bound_single(scene.repulsion, scene.radii)
    for merge in (True, False):
        est = estimate_basins(scene, k_a, 300, seed=1, merge=merge)
        assert not np.any(est.outcome == FlowOutcome.MERGED)
        assert set(np.unique(est.outcome)) <= {FlowOutcome.CONVERGED, FlowOutcome.STALLED, FlowOutcome.UNFINISHED}
