"""The grid pair check of NavScene (``first_overlap``) finds the same first overlapping pair as all pairs do."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.scenes.model import NavScene, Obstacle, first_overlap
from rantzer_envs.scenes.presets import FIG1_REPULSION


def brute_force(c: np.ndarray, r: np.ndarray) -> tuple[int, int] | None:
    for i in range(len(r)):
        for j in range(i + 1, len(r)):
            if np.linalg.norm(c[i] - c[j]) - r[i] - r[j] <= 0:
                return i, j
    return None


@pytest.mark.parametrize("seed", range(40))
def test_first_overlap_matches_all_pairs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 60))
    c = rng.uniform(-6, 6, (m, 2))
    r = rng.uniform(0.02, 1.0, m) * (1.0 if seed % 2 else 0.3)
    assert first_overlap(c, r) == brute_force(c, r)


def test_touching_discs_count_as_overlapping() -> None:
    c = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    r = np.array([0.5, 0.5, 0.1])
    assert first_overlap(c, r) == (0, 1)


def test_a_large_scene_is_validated_and_its_overlaps_are_named() -> None:
    g = np.arange(60) * 2.0
    c = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    obstacles = [Obstacle(center=(float(x), float(y)), radius=0.5) for x, y in c.tolist()]
    scene = NavScene(goal=(1.0, 1.0 + 60.0), repulsion=FIG1_REPULSION, obstacles=tuple(obstacles))
    assert len(scene.obstacles) == 3600
    obstacles[1234] = Obstacle(center=(c[1233][0] + 0.9, c[1233][1]), radius=0.5)
    with pytest.raises(ValueError, match=r"obstacles\[1233\] and obstacles\[1234\]: overlap"):
        NavScene(goal=(1.0, 1.0 + 60.0), repulsion=FIG1_REPULSION, obstacles=tuple(obstacles))
