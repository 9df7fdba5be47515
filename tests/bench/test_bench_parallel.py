"""Results do not depend on the backend or the worker count; sweep and formation runs."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

BASE = ["--suite", "paper", "--suite", "random", "--episodes", "10", "--chunk", "4", "--no-plots", "--quiet"]
POLICIES = ["--policy", "analytic:paper", "--policy", "random", "--policy", "analytic:k=0.3"]


def _episodes(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _run(bench: Any, tmp_path: Path, name: str, extra: list[str]) -> list[dict[str, str]]:
    proc = bench([*BASE, *POLICIES, *extra, "--out", name], timeout=180)
    assert proc.returncode == 0, proc.stderr
    return _episodes(tmp_path / name / "episodes.csv")


def test_two_workers_give_identical_outcomes(bench: Any, tmp_path: Path) -> None:
    one = _run(bench, tmp_path, "w1", ["--workers", "1"])
    two = _run(bench, tmp_path, "w2", ["--workers", "2"])
    assert len(one) == 3 * (3 + 10)
    assert two == one  # every column of every row
    assert {r["outcome"] for r in one} >= {"success", "collision"}
    docs = [json.loads((tmp_path / n / "results.json").read_text()) for n in ("w1", "w2")]
    assert docs[0]["results"] == docs[1]["results"]


@pytest.mark.slow
def test_ray_backend_gives_identical_outcomes(bench: Any, tmp_path: Path) -> None:
    one = _run(bench, tmp_path, "w1", ["--workers", "1"])
    ray = _run(bench, tmp_path, "ray", ["--backend", "ray", "--workers", "2"])
    assert ray == one


def test_gain_sweep_marks_bound_and_safe_gain(bench: Any, tmp_path: Path) -> None:
    proc = bench(["--suite", "paper", "--policy", "zero", "--sweep-gain", "0.4:4:2", "--quiet"])
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "rantzer-out"
    sweep = json.loads((out / "results.json").read_text())["sweep"]
    assert sweep["factors"] == pytest.approx([0.4, 4.0]) and sweep["paper_bound"] == 1.0
    curves = {c["label"]: c for c in sweep["curves"]}
    assert set(curves) == {"paper-fig1", "paper-fig1-narrow", "gap-trap"}
    # paper-fig1: M m1 = 0.051, so 0.4 x is k_a = 0.02 (trapped) and 4 x is 0.2 (reaches the goal)
    assert curves["paper-fig1"]["success_rate"] == [0.0, 1.0]
    assert curves["gap-trap"]["success_rate"] == [0.0, 0.0]  # its safe gain is ~49 x M m1
    assert curves["gap-trap"]["safe_ratio"] > 10 * curves["paper-fig1"]["safe_ratio"] > 0
    assert (out / "sweep-gain.png").stat().st_size > 0
    rows = _episodes(out / "episodes.csv")
    assert {r["policy"] for r in rows} == {"zero", "analytic:paper=0.4", "analytic:paper=4"}


def test_formation_env_runs_the_controller(bench: Any, tmp_path: Path) -> None:
    proc = bench(["--env", "formation", "--formation", "square", "--episodes", "3", "--quiet"])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "rantzer-out" / "results.json").read_text())
    assert set(doc["suites"]) <= {"preset", "random"} and "random" in doc["suites"]
    ctrl = doc["results"]["analytic:paper"]["random"]
    assert ctrl["success_rate"]["count"] == 3 and ctrl["collision_rate"]["count"] == 0
    assert doc["results"]["zero"]["random"]["stalled_rate"]["count"] == 3
    rows = _episodes(tmp_path / "rantzer-out" / "episodes.csv")
    assert all(r["path_ratio"] == "" for r in rows)  # undefined for formations
    assert (tmp_path / "rantzer-out" / "trajectories-random.png").exists()
