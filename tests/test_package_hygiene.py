"""The package stands alone and its modules form a layered graph.

* No import cycle: over every ``import`` statement of the package (function-level ones included), the
  module graph is acyclic.
* ``rantzer_envs.validation`` and ``rantzer_envs.seeding`` are leaves (nothing from the package but each other).
* No reference to files outside the repository or to the tracker's issue numbers in the package, its docs,
  the baselines, the scripts or the tests: the theory page is ``docs/theory.md``, cited by section name.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "rantzer_envs"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(path: Path, modules: set[str]) -> set[str]:
    """Package modules imported anywhere in ``path`` (``from pkg import sub`` counts as ``pkg.sub``)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in modules}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in modules:
                    out.add(sub)
                elif base in modules:
                    out.add(base)
    out.discard(name)
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports."""
    modules = _modules()
    names = set(modules)
    return {name: _imports(path, names) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle ``[a, b, ..., a]``, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_graph_sees_imports() -> None:
    graph = import_graph()
    assert "rantzer_envs.bench.config" in graph["rantzer_envs.bench.cli"]  # module level
    assert "rantzer_envs.bench.execute" in graph["rantzer_envs.bench.cli"]  # inside a function
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle_in_the_package() -> None:
    assert find_cycle(import_graph()) is None


@pytest.mark.parametrize("leaf", ["rantzer_envs.validation", "rantzer_envs.seeding"])
def test_leaf_modules_import_no_other_layer(leaf: str) -> None:
    assert import_graph()[leaf] <= {"rantzer_envs.validation"}


#: What the package must not cite: the outside theory file, paths outside the repository, issue numbers.
FORBIDDEN = re.compile(r"THEORY|shared/|\b[Ii]ssues? #?\d+")
TEXT_SUFFIXES = {".py", ".md", ".yml", ".yaml", ".txt", ".toml", ""}


def _user_facing_files() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "pyproject.toml"]
    for folder in ("rantzer_envs", "docs", "baselines", "scripts", "tests", ".ci"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.is_file() and path.suffix in TEXT_SUFFIXES and "__pycache__" not in path.parts:
                files.append(path)
    return [f for f in files if f.resolve() != Path(__file__).resolve()]


def test_the_package_cites_only_its_own_pages() -> None:
    hits = []
    for path in _user_facing_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if FORBIDDEN.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:100]}")
    assert hits == [], "\n".join(hits)


def test_the_citation_check_can_fail() -> None:
    assert FORBIDDEN.search("see THEORY.md section 2") and FORBIDDEN.search("(issue 5)")
    assert FORBIDDEN.search("/work/shared/paper") and not FORBIDDEN.search('docs/theory.md, "The gap trap"')
