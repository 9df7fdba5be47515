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


def test_bench_kinematics_times_by_cpu_time_on_request(capsys) -> None:
    module = load_script(SCRIPT, "bench_kinematics")
    assert module.CLOCKS["cpu"] is not module.CLOCKS["wall"]
    assert module.main(["--rows", "4", "--steps", "2", "--repeats", "1", "--clock", "cpu"]) == 0
    (line,) = capsys.readouterr().out.strip().splitlines()
    assert re.search(r"B=\s*4 M=8: holonomic .* us/step, unicycle .* us/step, ratio \d+\.\d+x", line)
