"""Fenced code blocks of the Markdown docs (README.md, docs/**/*.md), for the example tests."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^```([\w-]*)[ \t]*([^\n]*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
#: Info-string flag of a Python block that cannot run in CI (a human render window); keep at most two.
NO_RUN = "no-run"


@dataclass(frozen=True)
class Block:
    """One fenced block: its file, 1-based line, language, info-string flags and text."""

    path: Path
    line: int
    lang: str
    flags: str
    text: str

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def doc_files() -> list[Path]:
    """README.md and every Markdown page under docs/."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def blocks(lang: str | None = None) -> list[Block]:
    """All fenced blocks (of language ``lang`` when given), in file order."""
    out: list[Block] = []
    for path in doc_files():
        text = path.read_text(encoding="utf-8")
        for m in FENCE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            out.append(Block(path, line, m.group(1), m.group(2).strip(), m.group(3)))
    return [b for b in out if lang is None or b.lang == lang]


def shell_commands(block: Block) -> list[str]:
    """The command lines of a bash block, comments stripped (no continuation lines in our docs)."""
    out = []
    for raw in block.text.splitlines():
        line = raw.split("  #")[0].split(" # ")[0].strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


#: The comment that shows what a Python example prints: ``print(x)  # -> 3`` or a line ``# -> 3`` (``...``
#: stands for any text, e.g. a float that changes from run to run).
OUTPUT_MARK = "# -> "


def expected_output(block: Block) -> list[str]:
    """The ``# -> TEXT`` comments of a Python block, in order: what it must print."""
    out = []
    for line in block.text.splitlines():
        _, sep, shown = line.partition(OUTPUT_MARK)
        if sep:
            out.append(shown.rstrip())
    return out


def output_matches(expected: list[str], printed: str) -> str | None:
    """None when every expected line matches a printed line, in order (``...`` a wildcard); else the first
    expected line without a match."""
    lines = [line.rstrip() for line in printed.splitlines()]
    k = 0
    for want in expected:
        pattern = re.compile(".*".join(re.escape(part) for part in want.split("...")))
        while k < len(lines) and not pattern.fullmatch(lines[k]):
            k += 1
        if k == len(lines):
            return want
        k += 1
    return None


def unmarked_print_comments(block: Block) -> list[str]:
    """``print(...)`` lines with a trailing comment that is not an output mark (an unchecked output)."""
    return [
        line.strip()
        for line in block.text.splitlines()
        if "print(" in line and "  #" in line and OUTPUT_MARK not in line
    ]
