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
