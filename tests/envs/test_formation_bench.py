"""scripts/bench_formation.py: smoke runs of the speed section and a bounded soak (full soak: 10^5 steps)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
from script_loader import load_script as _load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_formation.py"


def _load() -> ModuleType:
    return _load_script(SCRIPT, "bench_formation")


def test_formation_section_returns_its_lines() -> None:
    bench = _load()
    import argparse

    parser = argparse.ArgumentParser()
    bench.add_formation_arguments(parser)
    argv = "--formation-steps 50 --formation-large-steps 3 --formation-repeats 1 --formation-sizes 20 60 --no-mpe"
    args = parser.parse_args(argv.split())
    lines = bench.run_formation_section(args)
    assert lines[0] == "## formation_v0"
    # a foreign namespace (bench_throughput.py's) falls back to the defaults for missing options
    small = argparse.Namespace(formation_steps=5, formation_large_steps=1, formation_repeats=1)
    small.formation_sizes, small.no_mpe = (10, 20), True
    assert any("ratio grid N=20 / N=10" in line for line in bench.run_formation_section(small))
    assert any(line.startswith("formation_v0 square N=4") for line in lines)
    assert any("ratio grid N=60 / N=20" in line for line in lines)


def test_script_runs_standalone() -> None:
    out = subprocess.run(
        [
            *(sys.executable, str(SCRIPT), "--formation-steps", "20", "--formation-large-steps", "2"),
            *("--formation-repeats", "1", "--formation-sizes", "10", "30", "--no-mpe", "--soak-steps", "50"),
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert "ratio grid N=30 / N=10" in out.stdout
    assert "soak random N=100: 50 steps" in out.stdout


@pytest.mark.slow
def test_soak_random_and_extreme_actions_stays_finite_and_flat() -> None:
    bench = _load()
    lines = bench.soak(6000, num_robots=100, seed=1)
    assert "all finite" in lines[0]
    growth_mb = float(lines[1].split("growth ")[1].split(" MB")[0])
    assert growth_mb < 5.0
