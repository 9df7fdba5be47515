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
    assert module.main(["--scenes", "1", "--starts", "300"]) == 0
    out = capsys.readouterr().out
    assert "safe_gain random seed=0" in out
    assert out.count("300 starts") == 2
    assert "wall" in out and "cpu" in out
