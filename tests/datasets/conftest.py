"""Fixtures of the dataset tests: every test writes its Minari datasets under its own tmp directory."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(autouse=True)
def minari_root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``MINARI_DATASETS_PATH`` for this test (no writes to ``~``, no network)."""
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root
