"""The batched start sampler draws exactly what ``sample_start`` draws, row by row, and leaves the same state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rantzer_envs.envs.nav import fast_kernels, row_stock, starts
from rantzer_envs.envs.nav.config import RandomScenes
from rantzer_envs.envs.nav.row_stock import RowStock
from rantzer_envs.envs.nav.sampler import layout_scene, sample_layout, sample_start
from rantzer_envs.envs.nav.starts import StartSampler
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.scenes.presets import nav_scene


def _no_start(scene: NavScene) -> NavScene:
    return dataclasses.replace(scene, start=None)


def _big(num_obstacles: int, half_size: float) -> NavScene:
    spec = RandomScenes(num_obstacles=num_obstacles, half_size=half_size)
    return _no_start(layout_scene(sample_layout(np.random.default_rng(3), spec, max_active=8), spec))


SCENES = {
    "paper-fig1": lambda: _no_start(nav_scene("paper-fig1")),
    "gap-trap": lambda: _no_start(nav_scene("gap-trap")),
    "forest": lambda: _no_start(nav_scene("forest")),
    "dense-600": lambda: _big(600, 20.0),
}


FAST = pytest.mark.parametrize("fast", [None, fast_kernels], ids=["numpy", "numba"])


@FAST
@pytest.mark.parametrize("name", sorted(SCENES))
def test_batched_starts_equal_the_per_row_draws(name: str, fast: object) -> None:
    scene = SCENES[name]()
    arena = scene.arena
    assert arena is not None
    seeds = range(40)
    want = [sample_start(np.random.default_rng(s), scene, arena) for s in seeds]
    rngs = [np.random.default_rng(s) for s in seeds]
    got = StartSampler(scene, arena, fast).draw(rngs)  # type: ignore[arg-type]
    np.testing.assert_array_equal(got, np.array(want))
    # the generators are left where sample_start leaves them: the next draws agree too
    after = [np.random.default_rng(s) for s in seeds]
    for rng in after:
        sample_start(rng, scene, arena)
    assert [r.random() for r in rngs] == [r.random() for r in after]


def test_rows_that_need_several_blocks_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    """With one point tested per chunk and a tight arena, rows go through chunks and blocks one by one."""
    monkeypatch.setattr(starts, "FIRST_POINTS", 1)
    scene = SCENES["dense-600"]()
    arena = scene.arena
    assert arena is not None
    seeds = range(100, 130)
    want = [sample_start(np.random.default_rng(s), scene, arena) for s in seeds]
    got = StartSampler(scene, arena).draw([np.random.default_rng(s) for s in seeds])
    np.testing.assert_array_equal(got, np.array(want))


@FAST
def test_no_free_start_names_the_scene(monkeypatch: pytest.MonkeyPatch, fast: object) -> None:
    monkeypatch.setattr(starts, "MAX_POINTS", 3)
    scene = SCENES["forest"]()
    arena = scene.arena
    assert arena is not None
    sampler = StartSampler(scene, arena, fast)  # type: ignore[arg-type]
    # a tiny budget: most seeds find nothing in their first three points
    with pytest.raises(ValueError, match="no start outside the repulsion zones"):
        sampler.draw([np.random.default_rng(s) for s in range(200)])


@pytest.mark.parametrize("name", ["paper-fig1", "dense-600"])
@FAST
def test_stocked_starts_are_the_successive_per_row_draws(
    name: str, monkeypatch: pytest.MonkeyPatch, fast: object
) -> None:
    """Starts drawn ahead for many rows (a small batch and few-row threshold, so both paths run) are what
    successive ``sample_start`` calls give, and after ``give_back`` the generators are where those leave them."""
    monkeypatch.setattr(row_stock, "FEW", 3)
    scene = SCENES[name]()
    arena = scene.arena
    assert arena is not None
    n = 24
    rngs: list[np.random.Generator | None] = [np.random.default_rng(50 + i) for i in range(n)]
    ref = [np.random.default_rng(50 + i) for i in range(n)]
    sampler = StartSampler(scene, arena, fast)  # type: ignore[arg-type]
    stock = RowStock(n, [(2,)], sampler.draw_counted, batch=5, fast=fast)  # type: ignore[arg-type]
    pick = np.random.default_rng(0)

    def rng_of(i: int) -> np.random.Generator:
        rng = rngs[i]
        assert rng is not None
        return rng

    for step in range(25):
        rows = np.arange(n) if step == 0 else np.flatnonzero(pick.random(n) < 0.3)
        (got,) = stock.take(rows, rng_of)
        want = [sample_start(ref[i], scene, arena) for i in rows.tolist()]
        np.testing.assert_array_equal(got, np.array(want).reshape(-1, 2))
    stock.give_back(rngs)
    for rng, after in zip(rngs, ref):
        assert rng is not None
        assert rng.bit_generator.state == after.bit_generator.state
