""":class:`Results` of a benchmark run: rates with intervals, paired tests, the per-episode table, the outputs;
collected from the finished jobs, with the ``--sweep-gain`` curves (success against ``k_a / (M m1)``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rantzer_envs.bench import report
from rantzer_envs.bench.metrics import OUTCOMES, EpisodeResult, PairedComparison, paired_comparisons, rate
from rantzer_envs.bench.plan import Plan, median_safe_ratio
from rantzer_envs.bench.report import CSV_COLUMNS
from rantzer_envs.bench.rollout import JobResult
from rantzer_envs.bench.specs import PolicySpec
from rantzer_envs.core.profile import FloatArray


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
        return report.format_table(self.document)

    def write(self, out: str | Path, *, plots: bool | None = None) -> list[Path]:
        """Write ``results.json``, ``episodes.csv`` and (``plots``, default the config's) the PNG plots.

        Returns the written paths. Without matplotlib the plots are skipped and a note is added.
        """
        from rantzer_envs.bench.plots import NO_MATPLOTLIB, plots_available

        path = Path(out)
        if path.exists() and not path.is_dir():
            raise ValueError(f"out={str(path)!r}: exists and is not a directory")
        path.mkdir(parents=True, exist_ok=True)
        report.write_json(self.document, path / "results.json")
        report.write_csv(self.episodes, path / "episodes.csv")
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
    doc = report.build_results(
        rows,
        policies=[p.text for p in plan.policies],
        suites={name: plan.suite_block(name) for name in plan.suites},
        config=plan.config_block(),
        sweep=sweep_block(plan, sweep_rows) if plan.config.factors else None,
        wall_seconds=wall_seconds,
    )
    return Results(plan, tuple(rows + sweep_rows), doc, trajectories, list(plan.notes))
