"""scripts/bench_resets.py: the reset and random-walk figures of a large world are printed with their targets."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from script_loader import load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_resets.py"


def test_both_figures_are_printed_with_their_targets(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--obstacles", "300", "--half-size", "20", "--resets", "3", "--steps", "200", "--repeats", "1"]
    assert load_script(SCRIPT, "bench_resets").main(argv) == 0
    out = capsys.readouterr().out
    assert "300 obstacles (half_size 20.0) against 8" in out
    assert re.search(
        r"reset: [0-9.]+ ms \(8\) / [0-9.]+ ms \(300\): [-+][0-9.]+ ms \(target <= 2.0 ms: (met|MISSED)\)", out
    )
    assert re.search(r"random walk with resets: .* [0-9.]+x \(target <= 1.5x: (met|MISSED)\)", out)


def test_bad_counts_exit_2_naming_the_flag(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        load_script(SCRIPT, "bench_resets").main(["--resets", "0"])
    assert exc.value.code == 2
    assert "--resets=0: must be >= 1" in capsys.readouterr().err
