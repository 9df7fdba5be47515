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
CSV_COLUMNS = (
    "policy",
    "suite",
    "scene",
    "episode",
    "seed",
    "outcome",
    "steps",
    "time_to_goal",
    "path_length",
    "straight_line",
    "path_ratio",
    "min_clearance",
    "control_effort",
    "final_distance",
)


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
    if v is None:
        return "-"
    return f"{100 * v:.0f}% [{100 * lo:.0f}-{100 * hi:.0f}]"


def _num(entry: dict[str, Any], key: str, fmt: str = ".3g") -> str:
    v = entry.get(key)
    return "-" if v is None else format(v, fmt)


COLUMNS = (
    ("policy", "left"),
    ("suite", "left"),
    ("n", "right"),
    ("success", "right"),
    ("collision", "right"),
    ("stalled", "right"),
    ("timeout", "right"),
    ("t goal (med)", "right"),
    ("path/line (med)", "right"),
    ("min clear", "right"),
    ("effort (mean)", "right"),
)
COMPARISON_COLUMNS = ("suite", "A", "B", "n", "A only", "B only", "p-value")
TITLE = "rantzer bench (rates with Wilson 95% intervals)"
COMPARISON_TITLE = "paired success, exact McNemar test"


def table_rows(doc: dict[str, Any]) -> list[list[str]]:
    """The rows of the results table: one per policy and suite, cells as printed."""
    rows = []
    for policy, per_suite in doc["results"].items():
        for suite, s in per_suite.items():
            rows.append(
                [
                    policy,
                    suite,
                    str(s["episodes"]),
                    _pct(s["success_rate"]),
                    _pct(s["collision_rate"]),
                    _pct(s["stalled_rate"]),
                    _pct(s["timeout_rate"]),
                    _num(s["time_to_goal"], "median"),
                    _num(s["path_ratio"], "median"),
                    _num(s["min_clearance"], "min"),
                    _num(s["control_effort"], "mean"),
                ]
            )
    return rows


def comparison_rows(doc: dict[str, Any]) -> list[list[str]]:
    """The rows of the paired-comparison table."""
    return [
        [c["suite"], c["policy_a"], c["policy_b"], str(c["n"]), str(c["a_only"]), str(c["b_only"]),
         f"{c['p_value']:.3g}"]
        for c in doc["comparisons"]
    ]  # fmt: skip


def plain_table(title: str, header: Sequence[str], rows: list[list[str]], right: Sequence[bool]) -> str:
    """A fixed-width text table (the table without the ``rich`` package)."""
    widths = [max([len(h)] + [len(r[k]) for r in rows]) for k, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        out = [c.rjust(w) if r else c.ljust(w) for c, w, r in zip(cells, widths, right)]
        return "  ".join(out).rstrip()

    rule = "  ".join("-" * w for w in widths)
    return "\n".join([title, line(header), rule, *(line(r) for r in rows)])


def format_table(doc: dict[str, Any]) -> str:
    """The results and comparison tables as plain text."""
    header = [name for name, _ in COLUMNS]
    right = [justify == "right" for _, justify in COLUMNS]
    text = plain_table(TITLE, header, table_rows(doc), right)
    if doc["comparisons"]:
        comp = plain_table(COMPARISON_TITLE, COMPARISON_COLUMNS, comparison_rows(doc), [False] * 7)
        text += "\n\n" + comp
    return text


def print_table(doc: dict[str, Any], *, console: Any = None) -> None:
    """Print the tables: a ``rich`` table when rich is installed (the ``train`` extra), plain text otherwise."""
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:
        print(format_table(doc))
        return
    con = console if console is not None else Console(width=None if sys.stdout.isatty() else 160)
    table = Table(title=TITLE, show_lines=False)
    for name, justify in COLUMNS:
        table.add_column(name, justify=justify, overflow="fold")  # type: ignore[arg-type]
    for row in table_rows(doc):
        table.add_row(*row)
    con.print(table)
    if doc["comparisons"]:
        comp = Table(title=COMPARISON_TITLE)
        for name in COMPARISON_COLUMNS:
            comp.add_column(name, overflow="fold")
        for row in comparison_rows(doc):
            comp.add_row(*row)
        con.print(comp)
