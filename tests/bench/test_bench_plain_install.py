"""``rantzer bench`` and ``rantzer audit`` without any extra: matplotlib, rich and the training stack made
unimportable. Tables are printed (plain text), JSON and CSV written, and one line says which extra adds plots."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

#: The extras' packages: ``render`` (matplotlib, pygame), ``train`` (rich, SB3, torch), ``ray``.
BLOCKED = ("matplotlib", "rich", "stable_baselines3", "torch", "pygame", "ray", "tqdm")


@pytest.fixture
def plain(tmp_path: Path) -> dict[str, str]:
    """An environment whose ``PYTHONPATH`` starts with stubs that refuse to import the extras' packages."""
    stubs = tmp_path / "no-extras"
    for name in BLOCKED:
        (stubs / name).mkdir(parents=True)
        (stubs / name / "__init__.py").write_text(f"raise ImportError('{name} is not installed (test stub)')\n")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["PYTHONPATH"] = os.pathsep.join([str(stubs), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _rantzer(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "rantzer_envs.cli", *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300, check=False)


def test_the_stubs_block_the_extras(plain: dict[str, str], tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", "import matplotlib"], env=plain, capture_output=True, text=True, check=False
    )
    assert proc.returncode != 0 and "not installed (test stub)" in proc.stderr


def test_bench_runs_without_extras(plain: dict[str, str], tmp_path: Path) -> None:
    proc = _rantzer(["bench", "--suite", "paper", "--workers", "1"], plain, tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "rantzer-out"
    doc = json.loads((out / "results.json").read_text())
    assert doc["policies"] == ["analytic:paper", "analytic:safe"]  # no PPO without the train extra
    rows = list(csv.DictReader((out / "episodes.csv").open(encoding="utf-8")))
    assert len(rows) == 2 * 3
    assert not list(out.glob("*.png"))
    notes = [line for line in proc.stderr.splitlines() if line.strip()]
    wanted = "rantzer bench: plots skipped: matplotlib is not installed (pip install 'rantzer-envs[render]' adds them)"
    assert notes == [wanted]
    assert "rantzer bench (rates with Wilson 95% intervals)" in proc.stdout  # the plain table
    assert "analytic:safe" in proc.stdout and "McNemar" in proc.stdout
    assert "Traceback" not in proc.stdout + proc.stderr


def test_audit_runs_without_extras(plain: dict[str, str], tmp_path: Path) -> None:
    proc = _rantzer(["audit", "paper-fig1", "--gain", "0.2"], plain, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "paper-fig1" in proc.stdout and "Traceback" not in proc.stderr
