"""``scripts/reproduce_paper.py --theorem7 --fast``: the quick Theorem 7 trial finds the dense square's certified
spurious minimum at 1.1 x bound (11), the counterexample presets keep theirs, and a narrow gap traps a goal task."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_theorem7_quick_mode(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "reproduce_paper.py"), "--out", str(tmp_path), "--theorem7", "--fast"],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "theorem7.json").read_text())
    trial = data["trial"]
    assert trial["gain_factors"] == [1.1, 10.0, 100.0]
    assert trial["specs"] >= 10 and trial["critical_points"]["saddle"] > 0
    found = trial["counterexamples"]
    assert found and min(c["num_robots"] for c in found) == 4
    square = next(c for c in found if c["scene"].startswith("square-dense"))
    assert square["factor"] == 1.1 and square["minimum"]["eigenvalues"][0] > 0
    assert square["basin_trapped"] == square["basin_samples"] > 0
    assert 1.1 < square["safe_gain_factor"] < 1.5
    presets = {p["scene"]: p for p in data["presets"]}
    assert presets["trap-square"]["spurious_minima_at"]["1.1"] >= 1
    assert presets["trap-random7"]["continued"]["10"] is not None  # still a certified minimum at 10 x bound (11)
    assert presets["trap-random7"]["safe_gain_factor"] > 10
    assert "counterexample square-dense1 (N=4" in proc.stdout
    worlds = data["goal_worlds"]
    gap = worlds["narrow_gap"]
    assert gap["flow_outcome"] == "stalled" and gap["minimum"]["spurious_minimum"]
    assert gap["minimum"]["eigenvalues"][0] > 0 and len(gap["minimum"]["eigenvalues"]) == 2 * gap["num_robots"]
    assert 1.1 < gap["start_safe_gain_factor"] < 10 and gap["wide_gap_flow_outcome"] == "converged"
    audit = worlds["audit"]
    assert audit["spurious_minima"] >= 1 and audit["safe_gain"] == float("inf")
    assert 0 < audit["trapped_fraction"] < 1
    assert worlds["gap_trap_episodes"]["count"] == 2
    assert all(f > 1.1 for f in worlds["gap_trap_episodes"]["safe_gain_factors"])
