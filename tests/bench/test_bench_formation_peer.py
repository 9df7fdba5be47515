"""``scripts/bench_formation.py`` picks MPE2's simple_spread by what is importable: v4 (mpe2 1.2), else v3 (1.0)."""

from __future__ import annotations

import sys
import types
from pathlib import Path
from typing import Any

import pytest
from script_loader import load_script as _load_script

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_formation.py"


def _script() -> Any:
    return _load_script(SCRIPT, "bench_formation_peer")


def _fake_mpe2(monkeypatch: pytest.MonkeyPatch, versions: tuple[str, ...]) -> None:
    """An ``mpe2`` package holding only the ``versions`` submodules (the others fail to import)."""
    for name in list(sys.modules):
        if name == "mpe2" or name.startswith("mpe2."):
            monkeypatch.delitem(sys.modules, name)
    package = types.ModuleType("mpe2")
    package.__path__ = []  # a package: submodules not in sys.modules fail to import
    monkeypatch.setitem(sys.modules, "mpe2", package)
    for v in versions:
        sub = types.ModuleType(f"mpe2.{v}")
        sub.parallel_env = lambda **kw: kw  # type: ignore[attr-defined]
        monkeypatch.setitem(sys.modules, f"mpe2.{v}", sub)


@pytest.mark.parametrize(
    ("installed", "picked"),
    [
        (("simple_spread_v4",), "simple_spread_v4"),  # mpe2 1.2
        (("simple_spread_v3",), "simple_spread_v3"),  # mpe2 1.0
        (("simple_spread_v3", "simple_spread_v4"), "simple_spread_v4"),  # the newest wins
    ],
)
def test_picks_the_importable_simple_spread(
    monkeypatch: pytest.MonkeyPatch, installed: tuple[str, ...], picked: str
) -> None:
    _fake_mpe2(monkeypatch, installed)
    name, module = _script().simple_spread()
    assert name == picked and module is sys.modules[f"mpe2.{picked}"]


def test_no_simple_spread_is_one_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_mpe2(monkeypatch, ())
    with pytest.raises(ImportError, match=r"simple_spread_v4, simple_spread_v3.*--no-mpe"):
        _script().simple_spread()
