"""The auditor's faster paths give the numbers of the plain ones, bit for bit: contiguous kernel tables, the
direct free-space test, lens grids scanned as stacks, grids trimmed to the lens and staged line searches."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.audit.field import SceneField
from rantzer_envs.audit.gamma import (
    AlignmentSample,
    alignment_points_many,
    bisect_scans,
    evaluate_alignment,
    scan_edges,
)
from rantzer_envs.audit.geometry import AuditGeometry, zone_index
from rantzer_envs.audit.lens import graded_axis, grid_minima_many, grid_tables, grid_terms, local_minima, pair_grid
from rantzer_envs.audit.newton import LEVELS, _backtrack
from rantzer_envs.core import navigation as ncore
from rantzer_envs.scenes import NavScene, gap_trap, random_scene
from tests.audit.test_audit_index import grid_map, mixed_radii

SCENES = [gap_trap(), random_scene(np.random.default_rng(3)), grid_map(6, 5), mixed_radii()]


def _probe_points(scene: NavScene, n: int = 3000) -> np.ndarray:
    rng = np.random.default_rng(11)
    lo, hi = scene.centers.min(axis=0) - 2, scene.centers.max(axis=0) + 2
    q = rng.uniform(lo, hi, size=(n, 2))
    o = rng.integers(len(scene.obstacles), size=n // 3)
    ang = rng.uniform(0, 2 * np.pi, size=o.size)
    rad = scene.inflated_radii[o] * rng.uniform(0.9, 1.05, size=o.size)
    near = scene.centers[o] + rad[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return np.concatenate([q, near, [[np.nan, 0.0], [0.0, np.inf]]])


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_contiguous_tables_and_free_test_give_the_same_numbers(scene):
    index = zone_index(scene)
    q = _probe_points(scene)
    centers, radii, valid = index.gather(q)
    cx, cy, r2, v2 = index.gather_xy(q)
    np.testing.assert_array_equal(np.stack([cx, cy], axis=-1)[valid], centers[valid])
    np.testing.assert_array_equal(r2[valid], radii[valid])
    np.testing.assert_array_equal(v2, valid)
    for order in (0, 1, 2):
        plain = ncore.gathered_repulsion(q, centers, radii, valid, scene.repulsion, order, True)
        split = ncore.gathered_repulsion_xy(q, cx, cy, r2, v2, scene.repulsion, order, True)
        for a, b in zip(plain, split):
            np.testing.assert_array_equal(a, b)
    free = ncore.gathered_repulsion(q, centers, radii, valid, scene.repulsion, 0)[0]
    assert (~free).sum() > 50
    np.testing.assert_array_equal(index.free(q), free)
    np.testing.assert_array_equal(SceneField(scene, index=index).free(q.reshape(-1, 1, 2)), free.reshape(-1, 1))


def _untrimmed_grid(scene: NavScene, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """The lens grid spanning the smaller zone's diameter across the centre line (before trimming)."""
    c, big_r, z = scene.centers, scene.inflated_radii, scene.zone_radii()
    axis = c[j] - c[i]
    dist = float(np.linalg.norm(axis))
    u_hat = axis / dist
    v_hat = np.array([-u_hat[1], u_hat[0]])
    gap = dist - big_r[i] - big_r[j]
    scale = float(min(z[i], z[j]))
    h0 = float(np.clip(gap / 8.0, 1e-6 * scale, 0.005 * scale))
    hmax = 0.015 * scale
    u = graded_axis(max(-z[i], dist - z[j]), min(z[i], dist + z[j]), float(big_r[i] + gap / 2.0), h0, hmax)
    v = graded_axis(-scale, scale, 0.0, h0, hmax)
    grid = c[i] + u[None, :, None] * u_hat + v[:, None, None] * v_hat
    region = (np.linalg.norm(grid - c[i], axis=-1) < z[i]) & (np.linalg.norm(grid - c[j], axis=-1) < z[j])
    return grid, region


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_lens_grids_keep_every_node_in_the_lens_and_stacks_scan_like_single_grids(scene):
    geo = AuditGeometry.of(scene)
    assert geo.pairs
    trimmed = [pair_grid(scene, i, j) for i, j in geo.pairs]
    full = [_untrimmed_grid(scene, i, j) for i, j in geo.pairs]
    assert sum(g.size for g, _ in trimmed) < sum(g.size for g, _ in full)
    for (g, r), (gf, rf) in zip(trimmed, full):
        np.testing.assert_array_equal(g[r], gf[rf])  # the same lens nodes, in the same order
    field = geo.field
    together = alignment_points_many(field, trimmed)
    for (g, r), pts, pts_full in zip(trimmed, together, alignment_points_many(field, full)):
        np.testing.assert_array_equal(pts, alignment_points_many(field, [(g, r)])[0])
        np.testing.assert_array_equal(pts, pts_full)
    grids = [g for g, _ in trimmed]
    for k in (0.05, 0.2):
        for g, found in zip(grids, grid_minima_many(field, grids, k)):
            np.testing.assert_array_equal(found, grid_minima_many(field, [g], k)[0])


def test_graded_axes_are_shared_and_read_only():
    a = graded_axis(-1.0, 1.0, 0.1, 1e-3, 0.02)
    assert graded_axis(-1.0, 1.0, 0.1, 1e-3, 0.02) is a
    with pytest.raises(ValueError):
        a[0] = 0.0


def test_staged_line_search_takes_the_first_acceptable_level():
    """``_backtrack`` tries the levels in stages: the accepted step is the longest acceptable one."""
    rng = np.random.default_rng(8)
    n = 400
    qa = np.stack([np.arange(n, dtype=np.float64), np.zeros(n)], axis=1)  # trial points (b, t): b names the point
    step = np.tile([0.0, 1.0], (n, 1))
    ka = np.full(n, 0.1)
    table = rng.normal(size=(n, LEVELS)) + 1.5  # merit of point b at level l (acceptable about 7% of the time)

    def merit(points: np.ndarray, gains: np.ndarray) -> np.ndarray:
        level = np.rint(-np.log2(points[:, 1])).astype(int)
        return table[points[:, 0].astype(int), level]

    base, slope = np.zeros(n), np.full(n, -1e-3)
    _q, t, accepted = _backtrack(None, qa, ka, step, merit, base, slope)  # type: ignore[arg-type]
    ts = 0.5 ** np.arange(LEVELS)
    good = table <= base[:, None] + ts[None, :] * slope[:, None]
    np.testing.assert_array_equal(accepted, good.any(axis=1))
    np.testing.assert_array_equal(t[accepted], ts[np.argmax(good, axis=1)][accepted])
    assert 0 < accepted.sum() < n and np.any(np.argmax(good, axis=1)[accepted] >= 4)


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_per_grid_tables_give_the_numbers_of_the_per_point_lookup(scene):
    """Lens grids evaluated with one obstacle table per grid (nodes and bisections) against the index's
    per-point and per-segment lookups: the same free masks, gradients, grid minima and points of ``Gamma``."""
    geo = AuditGeometry.of(scene)
    field = geo.field
    lens = [pair_grid(scene, i, j) for i, j in geo.pairs]
    grids = [g for g, _ in lens]
    tables = grid_tables(field, grids)
    assert tables is not None
    flat = np.concatenate([g.reshape(-1, 2) for g in grids])
    free, grad = grid_terms(field, grids, tables, share=False)
    free_ref, grad_ref = field.free_and_gradient(flat)
    np.testing.assert_array_equal(free, free_ref)
    np.testing.assert_array_equal(grad, grad_ref)
    for k in (0.05, 0.2):
        for a, b in zip(grid_minima_many(field, grids, k, (free, grad)), grid_minima_many(field, grids, k)):
            np.testing.assert_array_equal(a, b)
    fast = alignment_points_many(field, lens, (free, grad), tables)
    plain = alignment_points_many(field, lens)
    assert sum(p.shape[0] for p in plain) > 0
    for a, b in zip(fast, plain):
        np.testing.assert_array_equal(a, b)
    # a grid's table lists every obstacle whose zone holds one of its nodes
    for n, g in enumerate(grids):
        valid = tables[3][n]
        listed = set(zip(tables[0][n][valid].tolist(), tables[1][n][valid].tolist()))
        beta = scene.betas(g.reshape(-1, 2))
        inside = np.flatnonzero(np.any(beta < scene.repulsion.d, axis=0))
        assert {tuple(c) for c in scene.centers[inside].tolist()} <= listed


def _minima_by_neighbour(values: np.ndarray) -> np.ndarray:
    """One comparison per neighbour (the plain form of ``local_minima``)."""
    p, ny, nx = values.shape
    val = np.full((p, ny + 2, nx + 2), np.inf)
    val[:, 1:-1, 1:-1] = values
    is_min = np.isfinite(values)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                is_min &= values <= val[:, 1 + dy : ny + 1 + dy, 1 + dx : nx + 1 + dx]
    return is_min


def test_block_minima_are_the_neighbour_minima():
    rng = np.random.default_rng(4)
    for shape in [(3, 40, 57), (1, 1, 1), (2, 1, 9), (4, 7, 2)]:
        values = rng.integers(0, 4, size=shape).astype(np.float64)  # many ties
        values[rng.random(shape) < 0.1] = np.inf
        values[rng.random(shape) < 0.02] = np.nan
        np.testing.assert_array_equal(local_minima(values), _minima_by_neighbour(values))
        smooth = rng.normal(size=shape).cumsum(axis=1).cumsum(axis=2)
        assert local_minima(smooth).any()
        np.testing.assert_array_equal(local_minima(smooth), _minima_by_neighbour(smooth))


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_bisecting_every_lens_together_gives_gamma_batch_by_batch(scene):
    """``AuditGeometry.gamma`` bisects the edges of all lens grids in shared runs: the same sample of
    ``Gamma`` (points, gains, eigenvalues, owners) as bisecting each batch of grids on its own."""
    geo = AuditGeometry.of(scene)
    sample, owner = geo.gamma()
    parts, owners = [], []
    for batch in geo.pair_batches(limit=20_000):  # small batches: many runs of the old kind
        found = alignment_points_many(geo.field, [(g, r) for _, g, r in batch])
        pair_of = np.concatenate([np.full(p.shape[0], n, dtype=np.intp) for (n, _g, _r), p in zip(batch, found)])
        part, kept = evaluate_alignment(geo.field, np.concatenate(found), return_mask=True)
        parts.append(part)
        owners.append(pair_of[kept])
    ref = AlignmentSample.concat(parts)
    assert sample.points.shape[0] > 0
    np.testing.assert_array_equal(sample.points, ref.points)
    np.testing.assert_array_equal(sample.gains, ref.gains)
    np.testing.assert_array_equal(sample.min_eigenvalue, ref.min_eigenvalue)
    np.testing.assert_array_equal(owner, np.concatenate(owners))
    # and in runs smaller than one batch
    grids = [(g, r) for _, g, r in next(iter(geo.pair_batches()))]
    scan = scan_edges(geo.field, grids)
    small = bisect_scans(geo.field, [scan, scan_edges(geo.field, grids[:1])], limit=max(1, scan.a.shape[0] // 3))
    assert scan.a.shape[0] >= 3
    for a, b in zip(scan.points(small[0]), alignment_points_many(geo.field, grids)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("scene", SCENES, ids=lambda s: s.name)
def test_one_kernel_pass_for_the_alignment_sample(scene):
    """``evaluate_alignment`` takes the gradient and the Hessian from one pass of the local kernel: the same
    gains and eigenvalues as the field's own ``alignment_gain`` and ``hessian``."""
    geo = AuditGeometry.of(scene)
    lens = [pair_grid(scene, i, j) for i, j in geo.pairs]
    points = np.concatenate(alignment_points_many(geo.field, lens))
    sample, keep = evaluate_alignment(geo.field, points, return_mask=True)
    assert keep.sum() > 0
    k = geo.field.alignment_gain(points[keep])
    np.testing.assert_array_equal(sample.gains, k)
    w = np.linalg.eigvalsh(geo.field.hessian(points[keep], k))[:, 0]
    np.testing.assert_array_equal(sample.min_eigenvalue, w)
