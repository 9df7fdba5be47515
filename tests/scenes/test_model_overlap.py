"""NavScene's disjointness check finds the same first overlapping pair as the all-pairs loop, at any size."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.scenes import model
from rantzer_envs.scenes.model import NavScene, Obstacle
from rantzer_envs.scenes.presets import FIG1_REPULSION


def first_overlap_loop(c: np.ndarray, r: np.ndarray) -> tuple[int, int] | None:
    for i in range(len(r)):
        for j in range(i + 1, len(r)):
            if np.linalg.norm(c[i] - c[j]) - r[i] - r[j] <= 0:
                return i, j
    return None


@pytest.mark.parametrize("m", [2, 40, 700])
def test_first_overlap_matches_the_loop(m: int) -> None:
    rng = np.random.default_rng(m)
    side = int(np.ceil(np.sqrt(m)))
    g = np.arange(side, dtype=np.float64) * 2.0
    c = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)[:m].copy()
    r = rng.uniform(0.2, 0.9, m)
    assert model._first_overlap(c, r) is None and first_overlap_loop(c, r) is None
    for a, b in ((m - 1, 0), (m // 2, m // 5)):
        c2 = c.copy()
        c2[a] = c2[b] + [0.5 * (r[a] + r[b]), 0.0]  # a overlaps b
        got = model._first_overlap(c2, r)
        assert got is not None and got[:2] == first_overlap_loop(c2, r)


def test_large_overlapping_scene_is_rejected_naming_the_pair() -> None:
    obstacles = [Obstacle(center=(2.0 * k, 0.0), radius=0.5) for k in range(600)]
    obstacles[599] = Obstacle(center=(20.5, 0.0), radius=0.5)  # overlaps obstacles[10]
    with pytest.raises(ValueError, match=r"obstacles\[10\] and obstacles\[599\]: overlap"):
        NavScene(goal=(0.0, 50.0), repulsion=FIG1_REPULSION, obstacles=tuple(obstacles))
