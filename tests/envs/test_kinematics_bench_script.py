"""scripts/bench_kinematics.py runs and prints both steps and their ratio per batch size."""

from __future__ import annotations

import re
from pathlib import Path

from script_loader import load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_kinematics.py"


def test_bench_kinematics_prints_a_ratio_per_batch_size(capsys) -> None:
    module = load_script(SCRIPT, "bench_kinematics")
    assert module.main(["--rows", "1", "16", "--steps", "3", "--repeats", "1", "--env"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3
    assert re.fullmatch(r"single env: holonomic .* unicycle .* ratio \d+\.\d+x \(target <= 1\.2x\)", lines[2])
    lines = lines[:2]
    for line, rows in zip(lines, (1, 16)):
        assert re.search(rf"B=\s*{rows} M=8: holonomic .* us/step, unicycle .* us/step, ratio \d+\.\d+x", line)
