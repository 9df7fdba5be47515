"""``scripts/reproduce_paper.py --fast`` in a subprocess: the outcomes it draws and the bounds it tabulates."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.image import imread

from rantzer_envs.core.bounds import gain_bound_single, m1
from rantzer_envs.scenes import paper_fig1

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], str]:
    out = tmp_path_factory.mktemp("reproduce")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "reproduce_paper.py"), "--out", str(out), "--fast"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return out, json.loads((out / "outcomes.json").read_text()), proc.stdout


def _panel(panels: list[dict[str, Any]], scene: str, k_a: float | None = None) -> dict[str, Any]:
    found = [p for p in panels if p["scene"] == scene and (k_a is None or np.isclose(p["k_a"], k_a))]
    assert len(found) == 1, panels
    return found[0]


def test_figure1_outcomes(reproduced: tuple[Path, dict[str, Any], str]) -> None:
    _, outcomes, _ = reproduced
    fig1 = outcomes["figure1"]
    goal = paper_fig1().goal
    low = _panel(fig1, "paper-fig1", 0.02)
    assert low["outcome"] == "trapped"
    assert low["goal_distance"] > 1.0  # stuck below the obstacle row, far from q*
    assert np.asarray(low["final"])[1] < 0.0
    high = _panel(fig1, "paper-fig1", 0.2)
    assert high["outcome"] == "reached"
    assert np.linalg.norm(np.asarray(high["final"]) - goal) < 0.1
    narrow = _panel(fig1, "paper-fig1-narrow")
    assert narrow["outcome"] == "trapped"
    assert narrow["k_a_over_bound"] == pytest.approx(10.0)  # the paper's bound (6) holds ten times over
    assert narrow["goal_distance"] > 1.0
    for panel in fig1:
        assert panel["min_clearance"] > 0.0  # no trajectory enters an obstacle


def test_figure2_outcomes(reproduced: tuple[Path, dict[str, Any], str]) -> None:
    _, outcomes, _ = reproduced
    fig2 = outcomes["figure2"]
    assert {p["scene"] for p in fig2} == {"paper-fig2", "paper-fig2-wide"}
    for panel in fig2:
        assert panel["outcome"] == "formed"
        assert panel["min_surface_gap"] > 0.0
        final = np.asarray(panel["final"])
        # the corrected square: c_12 = (-0.02, 0), c_14 = (0, 0.02), up to translation
        assert final[0] - final[1] == pytest.approx([-0.02, 0.0], abs=2e-3)
        assert final[0] - final[3] == pytest.approx([0.0, 0.02], abs=2e-3)


def test_bounds_table(reproduced: tuple[Path, dict[str, Any], str]) -> None:
    out, outcomes, stdout = reproduced
    rows = {r["scene"]: r for r in outcomes["bounds"]}
    fig1 = rows["paper-fig1"]
    assert round(fig1["m1"], 4) == 0.0170
    assert round(fig1["paper_bound"], 4) == 0.0510
    scene = paper_fig1()
    assert fig1["m1"] == pytest.approx(m1(scene.repulsion, scene.radii, scene.robot_radius))
    assert fig1["paper_bound"] == pytest.approx(gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius))
    # the auditor's safe gain of the narrow scene exceeds 10 x M m1: why the third panel is trapped
    narrow = rows["paper-fig1-narrow"]
    assert narrow["safe_gain"] > 10 * narrow["paper_bound"]
    for name in ("paper-fig2", "paper-fig2-wide"):
        assert rows[name]["bound_11"] > 0 and rows[name]["m2"] > 0
    table = (out / "bounds.md").read_text()
    line = next(x for x in table.splitlines() if x.startswith("| paper-fig1 |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1] == "0.01700" and cells[2] == "0.05100"
    assert table in stdout


def test_figures_are_images(reproduced: tuple[Path, dict[str, Any], str]) -> None:
    out, _, _ = reproduced
    for name in ("fig1.png", "fig2.png"):
        img = imread(out / name)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400
        assert float(img[..., :3].std()) > 0.05  # not blank


def test_readme_bounds_table_is_current(reproduced: tuple[Path, dict[str, Any], str]) -> None:
    out, _, _ = reproduced
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split("<!-- BEGIN bounds")[1].split("-->", 1)[1].split("<!-- END bounds -->")[0]
    assert block.strip() == (out / "bounds.md").read_text(encoding="utf-8").strip()
