"""The outputs of ``rantzer bench``: :class:`Results` (rates with Wilson intervals, paired tests, the per-episode
table, the ``--sweep-gain`` curves) collected from the finished jobs, the terminal table, ``results.json`` (its
schema is ``docs/bench.md``'s, ``SCHEMA_VERSION`` below) and ``episodes.csv``; the plots are :mod:`.plots`."""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.bench.metrics import OUTCOMES, EpisodeResult, PairedComparison, paired_comparisons, rate, summarize
from rantzer_envs.bench.plan import Plan, median_safe_ratio
from rantzer_envs.bench.rollout import JobResult
from rantzer_envs.bench.specs import PolicySpec
from rantzer_envs.core.profile import FloatArray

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


@dataclass(frozen=True)
class Rate:
    """An outcome rate ``value = count / n`` with its Wilson 95% interval ``[low, high]``."""

    value: float
    low: float
    high: float
    count: int
    n: int


#: Recorded episodes per ``(suite, episode)``, then per policy: the result and the trajectory (navigation
#: ``(T + 1, 2)``, formation ``(T + 1, N, 2)``).
Trajectories = dict[tuple[str, int], dict[str, tuple[EpisodeResult, FloatArray]]]


@dataclass(frozen=True)
class Results:
    """What :func:`rantzer_envs.bench.run` returns: the plan, every episode (the policies', then the sweep
    points', in the order of ``episodes.csv``), the ``results.json`` document, the recorded trajectories of the
    plotted episodes, and the run's notes."""

    plan: Plan
    episodes: tuple[EpisodeResult, ...]
    document: dict[str, Any]
    trajectories: Trajectories = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def policies(self) -> list[str]:
        """The policy labels (spec strings) of the comparison, in order."""
        return list(self.document["policies"])

    @property
    def suites(self) -> list[str]:
        """The suite names, in order."""
        return list(self.document["suites"])

    def rate(self, policy: str, suite: str, outcome: str = "success") -> Rate:
        """The rate of ``outcome`` of ``policy`` on ``suite`` with its Wilson 95% interval."""
        if outcome not in OUTCOMES:
            raise ValueError(f"outcome={outcome!r}: must be one of {', '.join(OUTCOMES)}")
        try:
            entry = self.document["results"][policy][suite][f"{outcome}_rate"]
        except KeyError:
            raise ValueError(f"policy {policy!r} on suite {suite!r}: not in these results") from None
        lo, hi = entry["ci"]
        return Rate(entry["value"], lo, hi, entry["count"], entry["n"])

    def rates(self) -> dict[str, dict[str, dict[str, Rate]]]:
        """Every rate: ``rates()[policy][suite][outcome]``."""
        return {
            p: {s: {o: self.rate(p, s, o) for o in OUTCOMES} for s in per_suite}
            for p, per_suite in self.document["results"].items()
        }

    @property
    def comparisons(self) -> list[PairedComparison]:
        """Exact McNemar tests of success between every pair of policies, per suite."""
        main = set(self.policies)
        return paired_comparisons([r for r in self.episodes if r.policy in main])

    def records(self) -> list[dict[str, Any]]:
        """The per-episode table as records (the columns of ``episodes.csv``; undefined values are nan)."""
        return [{k: row[k] for k in CSV_COLUMNS} for row in (r.row() for r in self.episodes)]

    def columns(self) -> dict[str, list[Any]]:
        """The per-episode table as columns: ``pandas.DataFrame(results.columns())``."""
        rows = self.records()
        return {k: [row[k] for row in rows] for k in CSV_COLUMNS}

    def table(self) -> str:
        """The results and comparison tables as plain text."""
        return format_table(self.document)

    def write(self, out: str | Path, *, plots: bool | None = None) -> list[Path]:
        """Write ``results.json``, ``episodes.csv`` and (``plots``, default the config's) the PNG plots.

        Returns the written paths. Without matplotlib the plots are skipped and a note is added.
        """
        from rantzer_envs.bench.plots import NO_MATPLOTLIB, plots_available

        path = Path(out)
        if path.exists() and not path.is_dir():
            raise ValueError(f"out={str(path)!r}: exists and is not a directory")
        path.mkdir(parents=True, exist_ok=True)
        write_json(self.document, path / "results.json")
        write_csv(self.episodes, path / "episodes.csv")
        written = [path / "results.json", path / "episodes.csv"]
        if self.plan.config.plots if plots is None else plots:
            if plots_available():
                written += self._plots(path)
            elif NO_MATPLOTLIB not in self.notes:
                self.notes.append(NO_MATPLOTLIB)
        return written

    def _plots(self, out: Path) -> list[Path]:
        from rantzer_envs.bench import plots

        written = []
        for name, episodes in self.plan.suites.items():
            panels = [(e.scene, runs) for e in episodes if (runs := self.trajectories.get((name, e.episode)))]
            if panels:
                path = out / f"trajectories-{name}.png"
                plots.plot_trajectories(panels, path, title=f"rantzer bench: {name} suite")
                written.append(path)
        sweep = self.document.get("sweep")
        if sweep is not None:
            plots.plot_sweep(sweep, out / "sweep-gain.png")
            written.append(out / "sweep-gain.png")
        return written


def sweep_label(factor: float) -> str:
    """The policy label of one sweep point (the ``analytic:paper=F`` spec)."""
    return f"analytic:paper={factor:.6g}"


def sweep_policies(factors: Sequence[float]) -> tuple[PolicySpec, ...]:
    """``analytic:paper=F`` for every factor: ``k_a = F x M m1`` on every scene."""
    return tuple(PolicySpec(text=sweep_label(f), kind="analytic", gain="paper", factor=f) for f in factors)


def sweep_block(plan: Plan, results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """The ``sweep`` entry of ``results.json``: one curve per named scene, one per sampled suite.

    Each curve has ``success_rate`` and its Wilson ``ci`` per factor, and ``safe_ratio``: the
    auditor's safe gain over ``M m1`` (the median over the episodes for a sampled suite).
    """
    factors = plan.config.factors
    by_key = {(r.policy, r.suite, r.episode): r for r in results}
    curves = []
    for name, episodes in plan.suites.items():
        sampled = plan.suite(name).sampled
        groups: dict[str, list[Any]] = {}
        for e in episodes:
            groups.setdefault(name if sampled else e.scene_name, []).append(e)
        for label, eps in groups.items():
            rates = [rate([by_key[(sweep_label(f), name, e.episode)].outcome for e in eps], "success") for f in factors]
            curves.append(
                {
                    "label": f"{name} ({len(eps)} scenes)" if sampled else label,
                    "episodes": len(eps),
                    "success_rate": [r["value"] for r in rates],
                    "ci": [r["ci"] for r in rates],
                    "safe_ratio": median_safe_ratio(eps),
                }
            )
    return {"factors": list(factors), "x": "k_a / (M m1)", "paper_bound": 1.0, "curves": curves}


def collect(plan: Plan, main: Sequence[JobResult], swept: Sequence[JobResult], wall_seconds: float) -> Results:
    """The :class:`Results` of a plan's finished jobs: the policies' (``main``) and the sweep points' (``swept``)."""
    rows = [r for res in main for r in res.results]
    sweep_rows = [r for res in swept for r in res.results]
    trajectories: Trajectories = {}
    nav = plan.config.env == "nav"
    for res in main:
        for r, traj in zip(res.results, res.trajectories):
            if traj is not None:
                trajectories.setdefault((r.suite, r.episode), {})[r.policy] = (r, traj[:, 0] if nav else traj)
    doc = build_results(
        rows,
        policies=[p.text for p in plan.policies],
        suites={name: plan.suite_block(name) for name in plan.suites},
        config=plan.config_block(),
        sweep=sweep_block(plan, sweep_rows) if plan.config.factors else None,
        wall_seconds=wall_seconds,
    )
    return Results(plan, tuple(rows + sweep_rows), doc, trajectories, list(plan.notes))
