"""scripts/bench_nav_speed.py: every acceptance figure is printed with its peer and target; its large map."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_figure_is_printed_with_its_target(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--nav-steps", "200", "--nav-batch", "8", "--nav-batch-steps", "3", "--nav-sync-steps", "2"]
    argv += [
        "--nav-big-obstacles",
        "200",
        "--nav-stretch-batch",
        "16",
        "--nav-stretch-steps",
        "2",
        "--nav-repeats",
        "1",
    ]
    assert load("bench_throughput").main(argv) == 0
    out = capsys.readouterr().out
    for needle in (
        "CartPole-v1",
        "v1 / v0 (8 obstacles)",
        "v1 200-obstacle map / v1 8 obstacles",
        "memory of v1 batched B=8 on the 200-obstacle map",
        "v1 native / SyncVectorEnv: speed-up",
        "stretch B=16",
        "v1 batched kernels: numba",
        "v1 (numba)",
        "v0 (numpy)",
    ):
        assert needle in out, needle
    verdicts = re.findall(r"\(target (<=|>=) [0-9.]+(x| GB): (met|MISSED)\)", out)
    assert len(verdicts) == 7
    rates = [float(x.replace(",", "")) for x in re.findall(r"env-steps/s: v1 native 8 obstacles ([0-9,]+)", out)]
    assert rates and all(r > 0 for r in rates)


def test_verdicts_compare_in_the_right_direction() -> None:
    bench = load("bench_nav_speed")
    assert bench.verdict("single_vs_cartpole", 1.9).endswith("met)")
    assert bench.verdict("single_vs_cartpole", 2.1).endswith("MISSED)")
    assert bench.verdict("batch_vs_sync", 31.0).endswith("met)")
    assert bench.verdict("batch_vs_sync", 29.0).endswith("MISSED)")


def test_big_scene_is_seeded_dense_and_fits_the_default_k() -> None:
    bench = load("bench_nav_speed")
    scene = bench.big_scene(1000)
    again = bench.big_scene(1000)
    np.testing.assert_array_equal(scene.centers, again.centers)
    assert len(scene.obstacles) == 1000 and scene.start is None and scene.arena is not None
    side = scene.arena[1][0] - scene.arena[0][0]
    assert 1000 / side**2 == pytest.approx(bench.BIG_DENSITY)
