"""LICENSE says what pyproject.toml says (MIT); CITATION.cff cites the package and, as a reference, the paper."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import yaml

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def _words(text: str) -> str:
    return " ".join(text.replace("*", "").split())


def test_license_is_the_mit_text_of_pyproject() -> None:
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert PROJECT["license"] == "MIT" and text.startswith("MIT License\n")
    assert re.search(r"^Copyright \(c\) \d{4} the rantzer_envs developers$", text, re.MULTILINE)
    assert "WITHOUT WARRANTY OF ANY KIND" in text


def test_citation_cites_the_package_and_the_paper() -> None:
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == PROJECT["version"] and cff["license"] == PROJECT["license"]
    assert cff["title"].startswith("rantzer_envs") and cff["authors"] and cff["message"]
    (paper,) = cff["references"]
    assert paper["type"] == "conference-paper"
    assert [a["family-names"] for a in paper["authors"]] == ["Dimarogonas", "Kyriakopoulos"]
    assert all(a["given-names"] for a in paper["authors"])
    # the README names the same paper: its title and authors
    readme = _words((ROOT / "README.md").read_text(encoding="utf-8"))
    assert _words(paper["title"]) in readme
    assert "Dimarogonas & Kyriakopoulos" in readme
