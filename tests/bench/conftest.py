"""Helpers of the bench tests: run ``python -m rantzer_envs.cli bench`` in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def run_bench(args: list[str], cwd: Path, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """``rantzer bench ARGS`` in ``cwd`` with this directory on ``PYTHONPATH`` (the user policy module)."""
    env = dict(os.environ)
    env["MPLBACKEND"] = "Agg"
    env["SDL_VIDEODRIVER"] = "dummy"
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["RAY_AUTH_MODE"] = "disabled"
    cmd = [sys.executable, "-m", "rantzer_envs.cli", "bench", *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture
def bench(tmp_path: Path):  # type: ignore[no-untyped-def]
    """``bench(args)`` runs the CLI in ``tmp_path``; returns the completed process."""

    def _run(args: list[str], timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
        return run_bench(args, tmp_path, timeout)

    return _run
