"""scripts/bench_formation_v1.py: a tiny run prints every rate and every ratio with its target."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from script_loader import load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_formation_v1.py"
TINY = "--batch 8 --batch-16 4 --steps 3 --loop-copies 2 --loop-steps 3 --sizes 10 30 --large-obstacles 40"
TINY += " --large-steps 2 --repeats 1"


def test_every_figure_is_printed_with_its_target(capsys: pytest.CaptureFixture[str]) -> None:
    bench = load_script(SCRIPT, "bench_formation_v1")
    assert bench.main(TINY.split()) == 0
    out = capsys.readouterr().out
    assert out.startswith("## formation_v1 speed (kernels numba; load average")
    for name in ("v0 loop N=4", "v1 loop N=4", "v0 loop N=16", "v1 loop N=16", "batched N=4", "batched N=16"):
        rate = re.search(rf"^{re.escape(name)} +([0-9.]+) k agent-steps/s", out, re.M)
        assert rate is not None and float(rate.group(1)) > 0, name
    for name in ("batched N=4 / loop N=4", "batched N=16 / loop N=16", "t(N=large) / t(N=small)"):
        line = re.search(rf"^ratio {re.escape(name)}: ([0-9.]+) \(target [<>]= [0-9.]+\) (ok|MISSED)$", out, re.M)
        assert line is not None and float(line.group(1)) > 0, name
    assert "t(N=10)" in out and "t(N=30)" in out and "VMAS" not in out
    field = bench.scaling_field(1000)
    assert field["num_obstacles"] / (2 * field["half_size"]) ** 2 == pytest.approx(bench.SCALING_DENSITY)


def test_a_peer_path_without_vmas_exits_2_with_one_line(tmp_path: Path) -> None:
    cmd = [sys.executable, str(SCRIPT), *TINY.split(), "--peer-path", str(tmp_path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"--peer-path={tmp_path}: cannot import vmas from it (no vmas package "
                                                f"in {tmp_path})"]  # fmt: skip
