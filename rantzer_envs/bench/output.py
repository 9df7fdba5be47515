"""Outputs of ``rantzer bench``: the terminal table, ``results.json``, ``episodes.csv`` and the plots.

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


def print_table(doc: dict[str, Any], *, console: Any = None) -> None:
    """A rich table per policy and suite, then the paired comparisons."""
    from rich.console import Console
    from rich.table import Table

    con = console if console is not None else Console(width=None if sys.stdout.isatty() else 160)
    table = Table(title="rantzer bench (rates with Wilson 95% intervals)", show_lines=False)
    for name, justify in (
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
    ):
        table.add_column(name, justify=justify, overflow="fold")  # type: ignore[arg-type]
    for policy, per_suite in doc["results"].items():
        for suite, s in per_suite.items():
            table.add_row(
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
            )
    con.print(table)
    if doc["comparisons"]:
        comp = Table(title="paired success, exact McNemar test")
        for name in ("suite", "A", "B", "n", "A only", "B only", "p-value"):
            comp.add_column(name, overflow="fold")
        for c in doc["comparisons"]:
            comp.add_row(
                c["suite"], c["policy_a"], c["policy_b"], str(c["n"]), str(c["a_only"]), str(c["b_only"]),
                f"{c['p_value']:.3g}",
            )  # fmt: skip
        con.print(comp)


OUTCOME_MARKERS = {"success": "*", "collision": "X", "stalled": "s", "timeout": "d"}


def plot_trajectories(
    episodes: Sequence[tuple[Any, dict[str, tuple[EpisodeResult, np.ndarray]]]],
    path: Path,
    *,
    title: str,
) -> None:
    """Figure-1-style panels: one per navigation scene with every policy's path overlaid (marker by
    outcome); one per formation episode and policy (robots, graph and sensing discs).

    ``episodes`` holds ``(scene, {policy: (result, trajectory (T, 2) or (T, N, 2))})`` per scene.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from rantzer_envs.plotting import draw_formation_run, draw_nav_scene
    from rantzer_envs.scenes.model import NavScene

    panels = []
    for scene, runs in episodes:
        if isinstance(scene, NavScene):
            panels.append((scene, runs))
        else:  # a formation run is drawn alone: its colours are the robots'
            panels += [(scene, {policy: run}) for policy, run in runs.items()]
    n = len(panels)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(4.2 * cols, 4.2 * rows), dpi=90)
    axes = fig.subplots(rows, cols, squeeze=False)
    nav = [runs for scene, runs in panels if isinstance(scene, NavScene)]
    policies = list(dict.fromkeys(p for runs in nav for p in runs))
    colors = {p: f"C{k % 10}" for k, p in enumerate(policies)}
    # paths of several policies often coincide: wide solid lines under narrower dashed ones
    styles = {p: (("-", "--", "-.", ":")[k % 4], max(0.8, 2.6 - 0.5 * k)) for k, p in enumerate(policies)}
    for ax, (scene, runs) in zip(axes.flat, panels):
        some = next(iter(runs.values()))[0]
        if isinstance(scene, NavScene):
            draw_nav_scene(ax, scene)
            for policy, (result, traj) in runs.items():
                ls, lw = styles[policy]
                ax.plot(traj[:, 0], traj[:, 1], ls, lw=lw, color=colors[policy], zorder=3, label=policy)
                ax.plot(*traj[-1], OUTCOME_MARKERS[result.outcome], ms=8, color=colors[policy], zorder=5)
            ax.set_title(f"{scene.name}, seed {some.seed}", fontsize=9)
        else:
            draw_formation_run(ax, scene, next(iter(runs.values()))[1])
            label = some.policy if len(some.policy) <= 40 else "..." + some.policy[-37:]
            ax.set_title(f"{scene.name}, seed {some.seed}: {label} ({some.outcome})", fontsize=8)
    for ax in axes.flat[n:]:
        ax.set_axis_off()
    bottom = 0.0
    if policies:
        handles = [Line2D([], [], color=colors[p], ls=styles[p][0], lw=styles[p][1]) for p in policies]
        handles += [Line2D([], [], ls="", marker=m, color="0.2") for m in OUTCOME_MARKERS.values()]
        labels = policies + list(OUTCOME_MARKERS)
        fig.legend(handles, labels, loc="lower center", ncol=min(6, len(handles)), fontsize=8)
        bottom = 0.06 + 0.02 * (len(handles) // 6)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 0.97))
    fig.savefig(path)


def plot_sweep(sweep: dict[str, Any], path: Path) -> None:
    """Success rate against ``k_a / (M m1)``, with the paper bound (1) and each scene's safe gain marked."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), dpi=100)
    ax = fig.subplots()
    factors = np.asarray(sweep["factors"], dtype=np.float64)
    for k, curve in enumerate(sweep["curves"]):
        color = f"C{k % 10}"
        rates = np.array([np.nan if v is None else v for v in curve["success_rate"]], dtype=np.float64)
        lo = np.array([np.nan if c[0] is None else c[0] for c in curve["ci"]], dtype=np.float64)
        hi = np.array([np.nan if c[1] is None else c[1] for c in curve["ci"]], dtype=np.float64)
        ax.plot(factors, rates, "o-", color=color, label=f"{curve['label']} (n={curve['episodes']})")
        if curve["episodes"] >= 5:  # a band over one or two episodes would only hide the curves
            ax.fill_between(factors, lo, hi, color=color, alpha=0.15)
        safe = curve.get("safe_ratio")
        if safe is not None and math.isfinite(safe):
            ax.axvline(safe, color=color, ls=":", lw=1.2)
            ax.annotate("safe gain", (safe, 0.03 + 0.08 * k), color=color, fontsize=8, rotation=90)
    ax.axvline(1.0, color="k", ls="--", lw=1.0, label="paper bound k_a = M m1")
    ax.set_xscale("log" if factors.min() > 0 and factors.max() / factors.min() > 20 else "linear")
    ax.set_xlabel("k_a / (M m1)")
    ax.set_ylabel("success rate (Wilson 95% band when n >= 5)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    ax.set_title("analytic controller: success against the gain", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
