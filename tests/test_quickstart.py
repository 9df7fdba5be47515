"""Subprocess smoke tests: the Figure 1 check (``python -m rantzer_envs.fig1_check``, THEORY 7) and
``scripts/quickstart``."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def fig1_output() -> str:
    proc = subprocess.run(
        [sys.executable, "-m", "rantzer_envs.fig1_check"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_prints_m1_and_bound(fig1_output: str) -> None:
    match = re.search(r"m1 = ([0-9.]+), M\*m1 = ([0-9.]+)", fig1_output)
    assert match, fig1_output
    assert float(match.group(1)) == pytest.approx(0.0170, abs=1e-4)
    assert float(match.group(2)) == pytest.approx(0.051, abs=3e-4)


def _outcome(output: str, k_a: str) -> tuple[str, float, float]:
    match = re.search(rf"k_a = {re.escape(k_a)}\s*: (\w+)\s+at \(([-+0-9.]+), ([-+0-9.]+)\)", output)
    assert match, output
    return match.group(1), float(match.group(2)), float(match.group(3))


def test_low_gain_stalls_in_the_gap(fig1_output: str) -> None:
    outcome, x, y = _outcome(fig1_output, "0.02")
    assert outcome == "stalled"
    assert 0.5 < x < 0.6 and y < 0.5  # between the middle and the right obstacle, far from the goal (0, 3)


def test_high_gain_converges(fig1_output: str) -> None:
    outcome, x, y = _outcome(fig1_output, "0.2")
    assert outcome == "converged"
    assert (x**2 + (y - 3.0) ** 2) ** 0.5 < 0.05


def test_main_rejects_unknown_arguments() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "rantzer_envs.fig1_check", "--bogus"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2 and "--bogus" in proc.stderr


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
