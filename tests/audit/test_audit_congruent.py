"""Lens grids that are translates of one another (a map's congruent pairs with the same neighbours) share
the repulsion at their nodes: equal to rounding, and the same answers as evaluating every grid."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

from rantzer_envs.audit import lens
from rantzer_envs.audit.critical import find_critical_points
from rantzer_envs.audit.geometry import AuditGeometry
from rantzer_envs.audit.lens import congruent_classes, grid_tables, grid_terms, pair_grid, pair_grids
from rantzer_envs.audit.spectrum import trap_spectrum
from rantzer_envs.scenes import NavScene, Obstacle, random_scene
from rantzer_envs.scenes.spatial import planar_norm
from tests.audit.test_audit_index import grid_map

# every neighbour's zone overlapping; with the smaller discs the lens boxes of a pair also meet the zones
# of the next discs, so the pairs near the map's edges have neighbourhoods of their own
MAPS = [grid_map(6, 5), grid_map(7, 6, spacing=1.5, radius=0.3), grid_map(12, 9, spacing=1.55, radius=0.35)]


def _grids(scene: NavScene) -> tuple[AuditGeometry, list[np.ndarray], lens.GridTables]:
    geo = AuditGeometry.of(scene)
    grids = [pair_grid(scene, i, j)[0] for i, j in geo.pairs]
    tables = grid_tables(geo.field, grids)
    assert tables is not None
    return geo, grids, tables


@pytest.mark.parametrize("scene", MAPS, ids=["6x5", "7x6", "12x9"])
def test_translated_grids_share_their_terms_to_rounding(scene):
    geo, grids, tables = _grids(scene)
    first = congruent_classes(grids, tables)
    classes = set(first.tolist())
    assert 2 <= len(classes) < len(grids) // 4  # horizontal and vertical pairs, and the edges' variants
    for n, f in enumerate(first):  # a class holds translates: the same shape and the same table size
        assert grids[n].shape == grids[f].shape
        assert tables[3][n].sum() == tables[3][f].sum()
        np.testing.assert_allclose(grids[n] - grids[n][0, 0], grids[f] - grids[f][0, 0], rtol=0, atol=1e-12)
    free, grad = grid_terms(geo.field, grids, tables)
    free_all, grad_all = grid_terms(geo.field, grids, tables, share=False)
    np.testing.assert_array_equal(free, free_all)
    np.testing.assert_allclose(grad[free], grad_all[free], rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("scene", [*MAPS, random_scene(np.random.default_rng(3))], ids=["6x5", "7x6", "12x9", "random"])
def test_translated_pairs_get_moved_copies_of_one_grid(scene):
    pairs = AuditGeometry.of(scene).pairs
    c, z = scene.centers, scene.zone_radii()
    exact = scene.name.startswith("random")
    for (i, j), (grid_m, region_m) in zip(pairs, pair_grids(scene, pairs)):
        grid, _region = pair_grid(scene, i, j)
        if exact:  # no pair is a translate of another: every grid built as alone
            np.testing.assert_array_equal(grid_m, grid)
        np.testing.assert_allclose(grid_m, grid, rtol=0, atol=1e-12)
        # the region is exactly that of the moved nodes
        inside = (planar_norm(grid_m - c[i]) < z[i]) & (planar_norm(grid_m - c[j]) < z[j])
        np.testing.assert_array_equal(region_m, inside)


def test_grids_that_are_not_translates_stay_apart():
    scene = random_scene(np.random.default_rng(3))
    _geo, grids, tables = _grids(scene)
    np.testing.assert_array_equal(congruent_classes(grids, tables), np.arange(len(grids)))
    # two equal pairs, one of them moved by 1e-6 against its neighbour: no longer translates of each other
    a = (Obstacle((0.0, 0.0), 0.5), Obstacle((1.7, 0.0), 0.5))
    b = (Obstacle((10.0, 0.0), 0.5), Obstacle((11.7, 0.0), 0.5))
    moved = (Obstacle((20.0, 0.0), 0.5), Obstacle((21.7 + 1e-6, 0.0), 0.5))
    base = grid_map(1, 1)
    pairs = NavScene(goal=(5.0, 6.0), repulsion=base.repulsion, obstacles=a + b + moved)
    _geo, grids, tables = _grids(pairs)
    np.testing.assert_array_equal(congruent_classes(grids, tables), [0, 0, 2])


@pytest.mark.parametrize("scene", MAPS[1:], ids=["7x6", "12x9"])
def test_shared_terms_give_the_same_answers(scene, monkeypatch):
    """``Gamma``, the safe gain and the critical points with shared terms against every grid evaluated."""
    shared = AuditGeometry.of(scene)
    sample, owner = shared.gamma()
    sup = trap_spectrum(scene, geometry=shared).sup
    points = find_critical_points(scene, 0.05, geometry=shared)
    monkeypatch.setattr("rantzer_envs.audit.geometry.grid_terms", partial(grid_terms, share=False))
    plain = AuditGeometry.of(scene)
    sample_all, owner_all = plain.gamma()
    np.testing.assert_array_equal(owner, owner_all)
    np.testing.assert_allclose(sample.points, sample_all.points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sample.gains, sample_all.gains, rtol=1e-9)
    assert trap_spectrum(scene, geometry=plain).sup == pytest.approx(sup, rel=1e-9)
    again = find_critical_points(scene, 0.05, geometry=plain)
    assert [p.kind for p in points] == [p.kind for p in again]
    np.testing.assert_allclose([p.q for p in points], [p.q for p in again], rtol=0, atol=1e-9)
