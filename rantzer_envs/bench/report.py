"""Outputs of ``rantzer bench`` without plots: the terminal table, ``results.json`` and ``episodes.csv``.

The schema of ``results.json`` is documented in ``docs/bench.md`` (``SCHEMA_VERSION`` below).
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.bench.metrics import OUTCOMES, EpisodeResult, paired_comparisons, summarize

SCHEMA_VERSION = 1
CSV_COLUMNS = ("policy", "suite", "scene", "episode", "seed", "outcome", "steps", "time_to_goal", "path_length",
               "straight_line", "path_ratio", "min_clearance", "control_effort", "final_distance")  # fmt: skip


def _clean(value: Any) -> Any:
    """JSON-safe copy: non-finite floats become None (strict JSON has no NaN), numpy scalars become Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    return value


def build_results(
    results: Sequence[EpisodeResult],
    *,
    policies: Sequence[str],
    suites: dict[str, dict[str, Any]],
    config: dict[str, Any],
    sweep: dict[str, Any] | None = None,
    wall_seconds: float | None = None,
) -> dict[str, Any]:
    """The ``results.json`` document (see ``docs/bench.md``)."""
    from rantzer_envs import __version__

    table: dict[str, dict[str, Any]] = {}
    for policy in policies:
        table[policy] = {}
        for suite in suites:
            rows = [r for r in results if r.policy == policy and r.suite == suite]
            if rows:
                table[policy][suite] = summarize(rows)
    doc: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "rantzer_envs_version": __version__,
        "config": config,
        "policies": list(policies),
        "suites": suites,
        "outcomes": list(OUTCOMES),
        "results": table,
        "comparisons": [c.as_dict() for c in paired_comparisons(results)],
        "sweep": sweep,
        "wall_seconds": wall_seconds,
    }
    return _clean(doc)


def write_json(doc: dict[str, Any], path: Path) -> None:
    """Write strict JSON (no NaN)."""
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def write_csv(results: Sequence[EpisodeResult], path: Path) -> None:
    """``episodes.csv``: one row per episode and policy, columns :data:`CSV_COLUMNS`."""
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(CSV_COLUMNS))
        writer.writeheader()
        for r in results:
            row = r.row()
            writer.writerow({k: _fmt(row[k]) for k in CSV_COLUMNS})


def _fmt(value: Any) -> Any:
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.6g}"
    return value


def _pct(entry: dict[str, Any]) -> str:
    v, (lo, hi) = entry["value"], entry["ci"]
    return "-" if v is None else f"{100 * v:.0f}% [{100 * lo:.0f}-{100 * hi:.0f}]"


def _num(entry: dict[str, Any], key: str, fmt: str = ".3g") -> str:
    v = entry.get(key)
    return "-" if v is None else format(v, fmt)


#: The results table: a column's header and whether it is right-justified.
COLUMNS = (("policy", False), ("suite", False), ("n", True), ("success", True), ("collision", True),
           ("stalled", True), ("timeout", True), ("t goal (med)", True), ("path/line (med)", True),
           ("min clear", True), ("effort (mean)", True))  # fmt: skip
COMPARISON_COLUMNS = ("suite", "A", "B", "n", "A only", "B only", "p-value")
TITLE = "rantzer bench (rates with Wilson 95% intervals)"
COMPARISON_TITLE = "paired success, exact McNemar test"
Table = tuple[str, list[str], list[bool], list[list[str]]]


def tables(doc: dict[str, Any]) -> list[Table]:
    """``(title, header, right-justified, rows of cells as printed)`` of the results table (one row per policy
    and suite) and, when there are paired tests, of the comparison table."""
    rows = [
        [policy, suite, str(s["episodes"]), *(_pct(s[f"{o}_rate"]) for o in OUTCOMES),
         _num(s["time_to_goal"], "median"), _num(s["path_ratio"], "median"), _num(s["min_clearance"], "min"),
         _num(s["control_effort"], "mean")]
        for policy, per_suite in doc["results"].items()
        for suite, s in per_suite.items()
    ]  # fmt: skip
    out: list[Table] = [(TITLE, [c for c, _ in COLUMNS], [r for _, r in COLUMNS], rows)]
    if doc["comparisons"]:
        comp = [
            [c["suite"], c["policy_a"], c["policy_b"], str(c["n"]), str(c["a_only"]), str(c["b_only"]),
             f"{c['p_value']:.3g}"]
            for c in doc["comparisons"]
        ]  # fmt: skip
        out.append((COMPARISON_TITLE, list(COMPARISON_COLUMNS), [False] * len(COMPARISON_COLUMNS), comp))
    return out


def plain_table(title: str, header: Sequence[str], right: Sequence[bool], rows: list[list[str]]) -> str:
    """A fixed-width text table (the table without the ``rich`` package)."""
    widths = [max([len(h)] + [len(r[k]) for r in rows]) for k, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.rjust(w) if r else c.ljust(w) for c, w, r in zip(cells, widths, right)).rstrip()

    return "\n".join([title, line(header), "  ".join("-" * w for w in widths), *(line(r) for r in rows)])


def format_table(doc: dict[str, Any]) -> str:
    """The results and comparison tables as plain text."""
    return "\n\n".join(plain_table(*t) for t in tables(doc))


def print_table(doc: dict[str, Any], *, console: Any = None) -> None:
    """Print the tables: a ``rich`` table when rich is installed (the ``train`` extra), plain text otherwise."""
    try:
        from rich.console import Console
        from rich.table import Table as RichTable
    except ImportError:
        print(format_table(doc))
        return
    con = console if console is not None else Console(width=None if sys.stdout.isatty() else 160)
    for title, header, right, rows in tables(doc):
        table = RichTable(title=title)
        for name, r in zip(header, right):
            table.add_column(name, justify="right" if r else "left", overflow="fold")
        for row in rows:
            table.add_row(*row)
        con.print(table)
