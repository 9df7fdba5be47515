"""plot_report writes readable PNGs for navigation and formation reports and rejects mismatches."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from rantzer_envs.audit import audit_formation, audit_scene
from rantzer_envs.audit.plot import plot_report
from rantzer_envs.scenes import paper_fig1, paper_fig2


def test_navigation_and_formation_figures(tmp_path):
    scene = paper_fig1()
    report = audit_scene(scene, gain=0.02, basins=200)
    path = plot_report(scene, report, tmp_path / "fig1.png", dpi=50)
    image = imread(path)
    assert image.shape[0] > 200 and image.shape[1] > 2 * image.shape[0] * 0.9  # two panels side by side
    assert np.std(image[..., :3]) > 0.05  # not a blank canvas
    spec = paper_fig2()
    freport = audit_formation(spec, basins=20)
    fpath = plot_report(spec, freport, tmp_path / "fig2.png", dpi=50)
    assert imread(fpath).shape[0] > 200
    with pytest.raises(ValueError, match="plot"):
        plot_report(spec, report, tmp_path / "bad.png")


@pytest.mark.slow
def test_map_of_1000_obstacles_shows_the_trap(tmp_path):
    """A 1000-disc grid map with one narrow gap: the overview rings the spurious minimum and colours the
    two discs around it; the zoom shows that gap."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
    from bench_audit import grid_map

    from rantzer_envs.scenes import NavScene, Obstacle

    base = grid_map(1000)
    obstacles = list(base.obstacles)
    above = np.asarray(base.goal) + np.array([0.85, 3 * 1.7 + 0.85])
    a = int(np.argmin(np.linalg.norm(base.centers - above, axis=1)))
    b = int(np.argmin(np.linalg.norm(base.centers - (base.centers[a] + np.array([1.7, 0.0])), axis=1)))
    for k in (a, b):  # gap 1.7 - 2 x 0.84 = 0.02
        obstacles[k] = Obstacle(tuple(base.centers[k]), 0.84)
    scene = NavScene(goal=base.goal, repulsion=base.repulsion, obstacles=tuple(obstacles), arena=base.arena)
    report = audit_scene(scene, gain=0.02)
    assert report.spurious_minima == 1 and report.clusters[0].traps
    path = plot_report(scene, report, tmp_path / "map.png", dpi=60)
    image = imread(path)[..., :3]
    assert image.shape[1] > 1.8 * image.shape[0]
    red = (np.abs(image[..., 0] - 205 / 255) < 0.02) & (np.abs(image[..., 1] - 92 / 255) < 0.02)
    assert red[:, image.shape[1] // 2 :].mean() > 0.2  # the zoom is on the two discs of the gap
    assert 0 < red[:, : image.shape[1] // 2].sum() < 0.01 * red.size  # the overview marks them among 1000
