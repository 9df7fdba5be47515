"""The generated pages (env docs, CLI reference) match the live code; the tables read the live spaces."""

from __future__ import annotations

import argparse
import importlib.util
import re
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def gen_docs() -> ModuleType:
    spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "scripts" / "gen_docs.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    "rel",
    [
        "docs/envs/rantzer_nav.md",
        "docs/envs/rantzer_nav_v0.md",
        "docs/envs/formation_v0.md",
        "docs/envs/formation_v1.md",
        "docs/cli.md",
    ],
)
def test_committed_page_is_current(gen_docs: ModuleType, rel: str) -> None:
    committed = (ROOT / rel).read_text(encoding="utf-8")
    generated = gen_docs.PAGES[rel]()
    if rel == "docs/cli.md":  # argparse wraps a little differently across Python versions
        committed, generated = " ".join(committed.split()), " ".join(generated.split())
    assert committed == generated, f"{rel} is stale: run python scripts/gen_docs.py"


def test_check_mode_detects_a_stale_page(gen_docs: ModuleType, tmp_path: Path) -> None:
    for rel, make in gen_docs.PAGES.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(make(), encoding="utf-8")
    assert gen_docs.main(["--check", "--root", str(tmp_path)]) == 0
    page = tmp_path / "docs" / "cli.md"
    page.write_text(page.read_text() + "edited\n")
    assert gen_docs.main(["--check", "--root", str(tmp_path)]) == 1
    assert gen_docs.stale_pages(tmp_path) == ["docs/cli.md"]


def _rows(page: str, first_cell: str) -> list[list[str]]:
    return [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in page.splitlines()
        if line.startswith(f"| {first_cell}")
    ]


@pytest.mark.parametrize(("version", "rel"), [(1, "docs/envs/rantzer_nav.md"), (0, "docs/envs/rantzer_nav_v0.md")])
def test_nav_table_matches_live_space(gen_docs: ModuleType, version: int, rel: str) -> None:
    """Each row's slice picks entries whose live bounds are the ones printed."""
    page = (ROOT / rel).read_text()
    assert page.startswith(f"# RantzerNav-v{version}\n")
    env = gym.make(f"RantzerNav-v{version}")
    space = env.observation_space
    assert isinstance(space, gym.spaces.Box)
    table = page.split(f"`RantzerNav-v{version}` (table mode")[1].split(f"`RantzerNavFig1-v{version}` (table mode")[0]
    rows = [r for r in _rows(table, "") if r[1].startswith("`[")]
    covered = np.zeros(space.shape[0], dtype=int)
    for field, index, shape, low, high in rows:
        start, stop, *step = (int(x) for x in index.strip("`[]").split(":"))
        s = slice(start, stop, step[0] if step else None)
        covered[s] += 1
        assert shape == f"({len(range(*s.indices(space.shape[0])))},)", field
        assert float(low) == pytest.approx(float(space.low[s].min()), rel=1e-5), field
        assert float(high) == pytest.approx(float(space.high[s].max()), rel=1e-5), field
    assert np.all(covered == 1)  # every observation entry is documented exactly once
    assert f"`Box{space.shape}` float32" in page
    assert str(env.action_space) in page


def test_formation_table_matches_live_space() -> None:
    from rantzer_envs import formation_v0

    page = (ROOT / "docs/envs/formation_v0.md").read_text()
    env = formation_v0.parallel_env(formation="square")
    space = env.observation_space(env.possible_agents[0])
    live = page.split("### Live layout")[1].split("\n## ")[0]
    for name, s in env.layout.slices.items():
        (row,) = _rows(live, f"`{name}`")
        assert row[1] == f"`[{s.start}:{s.stop}]`"
        assert row[3] in {f"{float(v):.6g}" for v in space.low[s]} | {"-inf"}
    sizes = {r[0].strip("`"): int(r[5]) for r in _rows(page, "`") if len(r) == 9 and r[5].isdigit()}
    for name in ("paper-fig2", "square", "hexagon", "grid"):
        e = formation_v0.parallel_env(formation=name)
        assert sizes[name] == e.observation_space(e.possible_agents[0]).shape[0]


def test_cli_page_has_every_option() -> None:
    """Every ``--option`` of the live parsers appears in docs/cli.md."""
    from rantzer_envs.cli import build_parser

    page = (ROOT / "docs/cli.md").read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        section = page.split(f"## `rantzer {name}`")[1].split("\n## ")[0]
        for action in p._actions:
            for opt in action.option_strings:
                assert re.search(rf"{re.escape(opt)}\b", section), f"rantzer {name} {opt}"


def test_rst_roles_become_code_spans(gen_docs: ModuleType) -> None:
    text = "see :class:`~rantzer_envs.envs.nav.layout.NavObservationLayout` and :mod:`rantzer_envs.audit`, ``x``"
    assert gen_docs.rst_to_md(text) == "see `NavObservationLayout` and `rantzer_envs.audit`, `x`"
