"""Smoke test of scripts/bench_audit.py (small sizes), in process."""

from __future__ import annotations

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_audit.py"


def test_bench_audit_runs(capsys):
    spec = importlib.util.spec_from_file_location("bench_audit", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--scenes", "1", "--starts", "300", "--map-sizes", "12", "24"]) == 0
    out = capsys.readouterr().out
    assert "safe_gain random seed=0" in out
    # gap-trap, random seed 0, then the three basin runs of the maps without and with merging
    assert out.count("300 starts") == 8
    assert "full audit grid-3x4 (12 obstacles)" in out and "to 12 obstacles" in out
    assert "basins merge=False ratio of the 24-obstacle map" in out and "peak resident memory" in out
    assert "basins merge=True ratio of the 24-obstacle map" in out
    assert "wall" in out and "cpu" in out
    scene = module.grid_map(1000)
    assert len(scene.obstacles) == 1000 and scene.name == "grid-25x40"
