"""Doctests of every package module with ``>>>`` examples, and of the documentation scripts."""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import pkgutil
from pathlib import Path
from types import ModuleType

import pytest

import rantzer_envs

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ("gen_docs.py",)


def modules_with_examples() -> list[str]:
    """Package modules whose source contains a ``>>>`` prompt (found without importing the others)."""
    names = []
    for info in pkgutil.walk_packages(rantzer_envs.__path__, "rantzer_envs."):
        spec = importlib.util.find_spec(info.name)
        if spec is not None and spec.origin and spec.origin.endswith(".py"):
            if ">>>" in Path(spec.origin).read_text(encoding="utf-8"):
                names.append(info.name)
    return sorted(names)


def _run(module: ModuleType) -> doctest.TestResults:
    return doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)


def test_examples_exist() -> None:
    found = modules_with_examples()
    assert {"rantzer_envs.formation_v0", "rantzer_envs.plotting"} <= set(found), found


@pytest.mark.parametrize("name", modules_with_examples())
def test_module_doctests(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MPLBACKEND", "Agg")
    result = _run(importlib.import_module(name))
    assert result.attempted > 0
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"


@pytest.mark.parametrize("script", SCRIPTS)
def test_script_doctests(script: str) -> None:
    spec = importlib.util.spec_from_file_location(script.removesuffix(".py"), ROOT / "scripts" / script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = _run(module)
    assert result.attempted > 0 and result.failed == 0
