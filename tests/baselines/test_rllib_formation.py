"""One RLlib training iteration of baselines/rllib_formation.py (formation_v0, and formation_v1 with obstacles),
in its own cached virtual environment.

ray[rllib] pins gymnasium 1.2.2, so it cannot share the project venv. The venv lives at
``$RANTZER_RLLIB_VENV`` (default ``/tmp/rantzer-rllib-venv``) and is (re)built only when this checkout, its
pyproject.toml or the torch requirement changed: ``python -m venv``, then ``pip install torch==2.13.0``
(the CPU build, before ray so that no CUDA build is pulled), then ``pip install -e <repo>[rllib]``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VENV = Path(os.environ.get("RANTZER_RLLIB_VENV", "/tmp/rantzer-rllib-venv"))
TORCH = os.environ.get("RANTZER_TORCH", "torch==2.13.0")


def _stamp() -> str:
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    return f"{ROOT}\n{digest}\n{TORCH}\n"


def ensure_rllib_venv() -> Path:
    """The venv's python, installing into it only when the stamp differs."""
    python = VENV / "bin" / "python"
    stamp = VENV / ".rantzer-rllib-stamp"
    if python.exists() and stamp.exists() and stamp.read_text() == _stamp():
        return python
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True, timeout=300)
    pip = [str(python), "-m", "pip", "install", "-q"]
    subprocess.run([*pip, TORCH], check=True, timeout=1200)
    subprocess.run([*pip, "-e", f"{ROOT}[rllib]"], check=True, timeout=1800)
    stamp.write_text(_stamp())
    return python


@pytest.mark.slow
@pytest.mark.parametrize("version", [0, 1])
def test_one_rllib_iteration_with_a_shared_policy(version: int) -> None:
    python = ensure_rllib_venv()
    probe = subprocess.run(
        [str(python), "-c", "import gymnasium, ray; print(gymnasium.__version__, ray.__version__)"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert probe.stdout.split()[0].startswith("1.")  # the package imports with ray's gymnasium pin
    cmd = [
        str(python),
        str(ROOT / "baselines" / "rllib_formation.py"),
        "--iterations",
        "1",
        "--formation",
        "square",
        "--env-version",
        str(version),
    ]
    if version == 1:
        cmd += ["--obstacles", "4"]
    cmd += [
        "--max-cycles",
        "40",
        "--train-batch",
        "320",
        "--minibatch",
        "160",
        "--epochs",
        "1",
        "--num-cpus",
        "1",
    ]
    env = {**os.environ, "RAY_AUTH_MODE": "disabled", "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    lines = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith("{")]
    assert lines[0]["iteration"] == 1 and lines[0]["env_steps"] >= 320
    summary = lines[-1]
    assert summary["done"] is True and summary["iterations"] == 1
    assert math.isfinite(summary["episode_return_mean"])
