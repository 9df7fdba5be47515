"""docs/theory.md is the theory page the code cites: its sections are fixed, and every citation names one."""

from __future__ import annotations

import re

from doc_blocks import ROOT

#: The sections of docs/theory.md, in order (code and docs cite them by name). Sections may follow these.
SECTIONS = (
    "The model",
    "The repulsive profile",
    "Derivatives and traces",
    "The gain bounds",
    "The gap trap",
    "What is true",
    "Smaller errata",
    "Figure 1 of the paper",
    "Formations",
    "How the auditor computes it",
)
CITATION = re.compile(r'docs/theory\.md,? \(?"([^"]+)"')


def _headings() -> list[str]:
    text = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    return [line[3:].strip() for line in text.splitlines() if line.startswith("## ")]


def test_theory_page_has_the_cited_sections_in_order() -> None:
    headings = _headings()
    assert tuple(headings[: len(SECTIONS)]) == SECTIONS, headings


def test_every_citation_names_a_section() -> None:
    headings = set(_headings())
    bad = []
    files = [ROOT / "README.md", *ROOT.glob("docs/**/*.md")]
    for folder in ("rantzer_envs", "tests", "scripts", "baselines"):
        files += (ROOT / folder).rglob("*.py")
    for path in files:
        text = path.read_text(encoding="utf-8")
        for m in CITATION.finditer(text.replace("\n", " ")):
            if m.group(1) not in headings:
                bad.append(f"{path.relative_to(ROOT)}: {m.group(1)!r}")
    assert bad == []
    assert CITATION.search('see docs/theory.md, "The gap trap"').group(1) == "The gap trap"  # type: ignore[union-attr]
