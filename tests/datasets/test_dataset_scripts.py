"""Smoke tests of the dataset scripts (subprocesses, tiny sizes)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import minari
from dataset_helpers import TEST_ENV_ID

ROOT = Path(__file__).resolve().parents[2]


def run_script(name: str, args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MINARI_DATASETS_PATH": str(cwd / "unused-root")}
    cmd = [sys.executable, str(ROOT / "scripts" / name), *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300, check=False)


def test_make_datasets_writes_each_policy(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "datasets"
    args = ["--out", str(out), "--episodes", "1", "--env-id", TEST_ENV_ID, "--policy", "zero", "--policy", "random"]
    done = run_script("make_datasets.py", args, tmp_path)
    assert done.returncode == 0, done.stderr
    assert len(done.stdout.strip().splitlines()) == 2
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    assert minari.load_dataset("rantzer/nav-random/zero-v0").total_episodes == 1
    assert minari.load_dataset("rantzer/nav-random/random-v0").storage.metadata["rantzer"]["policy"] == "random"
    assert not (tmp_path / "unused-root").exists()


def test_bench_datasets_reports_the_ratio(tmp_path: Path) -> None:
    done = run_script("bench_datasets.py", ["--steps", "150", "--env-id", TEST_ENV_ID, "--max-ratio", "1e9"], tmp_path)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["steps"] >= 150 and report["ratio_recorded_over_plain"] > 0
    assert report["dataset_bytes"] > 0
