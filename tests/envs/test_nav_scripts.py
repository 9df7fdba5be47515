"""scripts/bench_throughput.py: a smoke run of its navigation section and a short soak (slow)."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import pytest
from script_loader import load_script as _load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_throughput.py"


def load_script() -> ModuleType:
    return _load_script(SCRIPT, "bench_throughput")


def test_bench_script_prints_both_ratios(capsys: pytest.CaptureFixture[str]) -> None:
    bench = load_script()
    argv = ["--nav-steps", "300", "--nav-batch", "16", "--nav-batch-steps", "20", "--nav-sync-steps", "5"]
    argv += ["--nav-big-obstacles", "300", "--nav-stretch-batch", "32", "--nav-stretch-steps", "3"]
    assert bench.main([*argv, "--nav-repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert "CartPole-v1" in out and "ratio" in out and "speed-up" in out and "SyncVectorEnv" in out


def test_bench_script_rejects_unknown_sections() -> None:
    with pytest.raises(SystemExit):
        load_script().main(["--section", "everything"])


@pytest.mark.slow
def test_short_soak_is_finite_and_memory_flat() -> None:
    bench = load_script()
    for lines, finite in (bench.soak_single(20_000), bench.soak_batched(200_000, num_envs=512)):
        assert finite, lines
        growth_line = lines[1]
        growth_mb = float(growth_line.split("growth ")[1].split(" MB")[0])
        assert growth_mb < 5.0, growth_line
