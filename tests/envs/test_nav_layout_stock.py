"""The vectorized scene sampler and the batched env's scene stock draw exactly what ``sample_layout`` draws."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.envs.nav import fast_kernels, row_stock
from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.envs.nav.layout_stock import Layouts, LayoutStock, sample_layouts, vectorizable
from rantzer_envs.envs.nav.sampler import BLOCK, Layout, sample_layout

SPECS = {
    "default": (RandomScenes(), None),
    "v1 K=8": (RandomScenes(), 8),
    # crowded: many scenes need more than one block (and many narrow pairs)
    "crowded": (RandomScenes(num_obstacles=12, half_size=3.0, radius_range=(0.2, 0.9), narrow_gap_prob=0.6), None),
    "robot radius": (RandomScenes(robot_radius=0.2, min_start_goal=6.0), None),
    "empty": (RandomScenes(num_obstacles=0), None),
    # not vectorizable: drawn row by row
    "disjoint": (RandomScenes(disjoint_zones=True, num_obstacles=5), None),
    "zone limit": (RandomScenes(num_obstacles=10), 8),
}


def _as_layout(lay: Layouts, j: int) -> Layout:
    start, goal = lay.start[j].tolist(), lay.goal[j].tolist()
    centers = list(zip(lay.cx[j].tolist(), lay.cy[j].tolist()))
    return Layout(centers, lay.radius[j].tolist(), (goal[0], goal[1]), (start[0], start[1]))


@pytest.mark.parametrize("name", ["default", "crowded", "robot radius", "empty"])
def test_sample_layouts_equals_sample_layout_on_every_block_it_accepts(name: str) -> None:
    spec, _ = SPECS[name]
    assert vectorizable(spec, None)
    seeds = range(400)
    blocks = np.stack([np.random.default_rng(s).random(BLOCK) for s in seeds])
    lay, ok = sample_layouts(blocks, spec)
    for s in seeds:
        if ok[s]:
            assert _as_layout(lay, s) == sample_layout(np.random.default_rng(s), spec)
    assert ok.mean() > 0.5
    if name == "crowded":
        assert not ok.all()  # the fallback is exercised


def test_a_scene_that_fits_its_block_is_accepted() -> None:
    """Every default scene whose draws stay in the first block is accepted (the fast path is the common one)."""
    spec = RandomScenes()
    blocks = np.stack([np.random.default_rng(s).random(BLOCK) for s in range(300)])
    _, ok = sample_layouts(blocks, spec)
    for s in range(300):
        rng = np.random.default_rng(s)
        sample_layout(rng, spec)
        fits = rng.bit_generator.state == _after_one_block(s)
        assert ok[s] == fits


def _after_one_block(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    rng.random(BLOCK)
    return rng.bit_generator.state


@pytest.mark.parametrize("fast", [None, fast_kernels], ids=["numpy", "numba"])
@pytest.mark.parametrize("name", sorted(SPECS))
def test_stock_gives_each_row_its_successive_scenes(name: str, monkeypatch: pytest.MonkeyPatch, fast: object) -> None:
    """Rows reset in random order take what successive ``sample_layout`` calls of their generator give, and
    after ``give_back`` the generators are where those calls leave them."""
    monkeypatch.setattr(row_stock, "FEW", 3)
    spec, max_active = SPECS[name]
    n = 40
    rngs: list[np.random.Generator | None] = [np.random.default_rng(100 + i) for i in range(n)]
    ref = [np.random.default_rng(100 + i) for i in range(n)]
    stock = LayoutStock(spec, max_active, n, batch=6, fast=fast)  # type: ignore[arg-type]
    pick = np.random.default_rng(0)

    def rng_of(i: int) -> np.random.Generator:
        rng = rngs[i]
        assert rng is not None
        return rng

    for step in range(30):
        rows = np.arange(n) if step == 0 else np.flatnonzero(pick.random(n) < 0.25)
        got = stock.take(rows, rng_of)
        for j, i in enumerate(rows.tolist()):
            assert _as_layout(got, j) == sample_layout(ref[i], spec, max_active)
    stock.give_back(rngs)
    for rng, want in zip(rngs, ref):
        assert rng is not None
        assert rng.bit_generator.state == want.bit_generator.state


@pytest.mark.parametrize("fast", [None, fast_kernels], ids=["numpy", "numba"])
def test_forgotten_rows_draw_from_their_new_generator(fast: object) -> None:
    spec = RandomScenes()
    n = 20
    rngs = [np.random.default_rng(i) for i in range(n)]
    stock = LayoutStock(spec, None, n, batch=4, fast=fast)  # type: ignore[arg-type]
    stock.take(np.arange(n), lambda i: rngs[i])
    rngs[3] = np.random.default_rng(999)
    stock.forget([3])
    got = stock.take(np.array([3]), lambda i: rngs[i])
    assert _as_layout(got, 0) == sample_layout(np.random.default_rng(999), spec)
