"""Subprocess smoke tests: Figure 1 of the paper through ``rantzer audit`` (docs/theory.md, "Figure 1 of the
paper") and ``scripts/quickstart``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest


def _audit(gain: str) -> dict[str, Any]:
    proc = subprocess.run(
        [sys.executable, "-m", "rantzer_envs.cli", "audit", "paper-fig1", "--gain", gain, "--json"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return dict(json.loads(proc.stdout))


def test_figure1_bound_and_trap_in_the_gaps() -> None:
    low = _audit("0.02")
    assert low["m1"] == pytest.approx(0.0170, abs=1e-4)
    assert low["paper_bound"] == pytest.approx(0.051, abs=3e-4)
    spurious = [c["q"] for c in low["critical_points"] if c["kind"] == "minimum" and not c["is_goal"]]
    assert spurious, low["critical_points"]  # k_a = 0.02 < M m1: the robot can be trapped ...
    for x, y in spurious:  # ... between the middle and an outer obstacle, far from the goal (0, 3)
        assert 0.5 < abs(x) < 0.6 and y < 0.5


def test_figure1_high_gain_has_the_goal_as_only_minimum() -> None:
    high = _audit("0.2")
    minima = [c for c in high["critical_points"] if c["kind"] == "minimum"]
    assert len(minima) == 1 and minima[0]["is_goal"]


def test_quickstart_script_runs_the_benchmark(tmp_path: Path) -> None:
    """``scripts/quickstart`` (install step skipped: the test venv already covers its extras) runs ``rantzer
    bench`` and writes its outputs; extra arguments reach the benchmark."""
    root = Path(__file__).resolve().parents[1]
    venv = Path(sys.executable).resolve().parents[1]
    env = {**os.environ, "RANTZER_VENV": str(venv), "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        ["bash", str(root / "scripts" / "quickstart"), "--episodes", "2", "--no-plots", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env=env,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads((tmp_path / "results.json").read_text())
    assert "analytic:paper" in json.dumps(results)
    header = (tmp_path / "episodes.csv").read_text().splitlines()[0].split(",")
    assert {"policy", "scene", "episode", "seed", "outcome"} <= set(header)
