"""Write ``docs/results.md`` (and the README's summary table) from the ``results.json`` of ``rantzer bench`` runs.

Regenerate everything in one command (runs the benches of :data:`RUNS` one after the other with one worker
each: CPU minutes, about an hour on a 2-core machine)::

    python scripts/gen_results.py

From runs made already (each a ``rantzer bench ... --out DIR``; the directory, or its ``results.json``)::

    python scripts/gen_results.py --from OUT/paper OUT/random --out docs/results.md --no-readme

The page holds, per run, the command, the table of outcome rates (Wilson 95% intervals) and the exact McNemar
tests of the paired successes; the README's summary (success per policy and suite) is written between its
``<!-- BEGIN results summary -->`` and ``<!-- END results summary -->`` markers. Checkpoint paths are shown
relative to the repository (or by file name), so the page names no machine path; a path that would remain is
an error.
"""

from __future__ import annotations

import argparse
import datetime
import json
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "results.md"
README = ROOT / "README.md"
SUMMARY_BEGIN = "<!-- BEGIN results summary: written by scripts/gen_results.py -->"
SUMMARY_END = "<!-- END results summary -->"

_MODELS = "baselines/models"
_NAV_POLICIES = [
    f"sb3:PPO:{_MODELS}/ppo-RantzerNav-v1.zip",
    f"sb3:PPO:{_MODELS}/ppo-trap-RantzerNav-v1.zip",
    f"sb3:PPO:{_MODELS}/ppo-RantzerNav-v0.zip",
    "analytic:paper",
    "analytic:safe",
    "analytic:safe:gradient",
]
NAV_SUITES = ("paper", "random", "dense", "trap", "forest")
#: The runs of the page: a name and the ``rantzer bench`` arguments (``--out`` and ``--quiet`` are added): the
#: holonomic robot suite by suite, the unicycle on the sampled suites (its default policies: the offset-point
#: and gradient-tracking baselines and the unicycle PPO), the formation suites (the formation default run).
RUNS: tuple[tuple[str, list[str]], ...] = (
    *((suite, [arg for p in _NAV_POLICIES for arg in ("--policy", p)] + ["--suite", suite]) for suite in NAV_SUITES),
    ("unicycle", ["--env-arg", "kinematics=unicycle", *(a for s in NAV_SUITES[1:] for a in ("--suite", s))]),
    ("formation", ["--env", "formation"]),
)
#: Arguments of every run: seeded, one worker (the results do not depend on it), no plots.
COMMON = ["--seed", "0", "--workers", "1", "--no-plots"]
#: What a machine path looks like: a POSIX absolute path under a usual root, a home folder, a Windows drive.
MACHINE_PATH = re.compile(r"(?<![\w.])(/(tmp|work|home|Users|var|private|root|mnt|opt)/|~/|[A-Za-z]:\\)")


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--from", dest="inputs", type=Path, nargs="+", default=None, metavar="DIR",
                   help="existing bench outputs (a --out directory or its results.json), in page order; "
                        "default: run the benches of RUNS")  # fmt: skip
    p.add_argument("--work", type=Path, default=None, help="where the runs write (default: a temporary folder)")
    p.add_argument("--out", type=Path, default=PAGE, help="the page to write (default docs/results.md)")
    p.add_argument("--readme", action=argparse.BooleanOptionalAction, default=True,
                   help="also rewrite the README's summary table (default: yes)")  # fmt: skip
    p.add_argument("--commit", default=None, help="commit named in the header (default: git describe of HEAD)")
    return p


def bench_command(args: Sequence[str]) -> str:
    """The ``rantzer bench`` command line of a run, as the page shows it."""
    return " ".join(["rantzer bench", *args, *COMMON])


def run_benches(work: Path) -> list[Path]:
    """Run every bench of :data:`RUNS` into ``work/<name>``; returns the ``results.json`` paths."""
    out = []
    for name, args in RUNS:
        target = work / name
        argv = [sys.executable, "-m", "rantzer_envs.bench", *args, *COMMON, "--quiet", "--out", str(target)]
        print(f"gen_results: {bench_command(args)}", flush=True)
        subprocess.run(argv, check=True, cwd=ROOT)
        out.append(target / "results.json")
    return out


def load(path: Path) -> dict[str, Any]:
    """A ``results.json`` document (``path`` is the file or the ``--out`` directory holding it)."""
    file = path / "results.json" if path.is_dir() else path
    if not file.is_file():
        raise ValueError(f"--from={str(path)!r}: no results.json there (a `rantzer bench --out` directory)")
    doc = json.loads(file.read_text(encoding="utf-8"))
    if not isinstance(doc, dict) or "results" not in doc or "config" not in doc:
        raise ValueError(f"{str(file)!r}: not a rantzer bench results.json (no 'results' / 'config')")
    return doc


def policy_label(spec: str) -> str:
    """``spec`` with a checkpoint path shown relative to the repository, or by its file name."""
    kind, sep, rest = spec.partition(":")
    if kind != "sb3" or not sep:
        return spec
    algo, _, path = rest.partition(":")
    p = Path(path)
    if p.is_absolute():
        try:
            path = p.resolve().relative_to(ROOT).as_posix()
        except ValueError:
            path = p.name
    return f"sb3:{algo}:{path}"


def short_label(spec: str) -> str:
    """A checkpoint by its file stem (``ppo-RantzerNav-v1``), any other policy by its spec."""
    if spec.startswith("sb3:"):
        return f"`{Path(spec.split(':', 2)[2]).stem}`"
    return f"`{spec}`"


def _pct(entry: dict[str, Any]) -> str:
    if entry.get("value") is None:
        return "-"
    lo, hi = entry["ci"]
    return f"{100 * entry['value']:.0f}% [{100 * lo:.0f}-{100 * hi:.0f}]"


def _num(stats: dict[str, Any], key: str) -> str:
    value = stats.get(key)
    return "-" if value is None else f"{value:.3g}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def run_command(doc: dict[str, Any]) -> str:
    """The ``rantzer bench`` command that reproduces ``doc`` (from its recorded config)."""
    cfg = doc["config"]
    args: list[str] = []
    if cfg.get("env") == "formation":
        args += ["--env", "formation"]
        if cfg.get("formation") is not None:
            args += ["--formation", str(cfg["formation"])]
    for key, value in (cfg.get("env_args") or {}).items():
        args += ["--env-arg", f"{key}={value}"]
    for spec in doc["policies"]:
        args += ["--policy", policy_label(spec)]
    for suite in cfg.get("suites", []):
        args += ["--suite", suite]
    if cfg.get("episodes") is not None:
        args += ["--episodes", str(cfg["episodes"])]
    if cfg.get("env_version") not in (None, 1):
        args += ["--env-version", str(cfg["env_version"])]
    return " ".join(["rantzer bench", *args, "--seed", str(cfg.get("seed", 0)), "--workers", "1", "--no-plots"])


def run_section(doc: dict[str, Any]) -> list[str]:
    """The page's section of one run: heading, command, results table, paired tests."""
    cfg = doc["config"]
    name = ", ".join(doc["suites"])
    if cfg.get("formation") is not None:
        name = f"formation `{cfg['formation']}`"
    kinematics = (cfg.get("env_args") or {}).get("kinematics")
    if kinematics is not None:
        name += f" ({kinematics})"
    wall = doc.get("wall_seconds")
    lines = [f"## {name}", "", "```bash", run_command(doc), "```", ""]
    if wall is not None:
        workers = int(cfg.get("workers") or 1)
        how = "one worker" if workers == 1 else f"{workers} workers"
        lines += [f"Wall time {wall:.0f} s ({how}; it depends on the machine and its load).", ""]
    header = ["policy", "suite", "n", "success", "collision", "stalled", "timeout", "t goal (med)",
              "path/line (med)", "min clear", "effort (mean)"]  # fmt: skip
    rows = []
    for spec, per_suite in doc["results"].items():
        for suite, s in per_suite.items():
            rows.append([
                f"`{policy_label(spec)}`", suite, str(s["episodes"]),
                *(_pct(s[f"{o}_rate"]) for o in ("success", "collision", "stalled", "timeout")),
                _num(s["time_to_goal"], "median"), _num(s["path_ratio"], "median"),
                _num(s["min_clearance"], "min"), _num(s["control_effort"], "mean"),
            ])  # fmt: skip
    lines += [*_table(header, rows), ""]
    comparisons = doc.get("comparisons") or []
    if comparisons:
        lines += ["Paired successes, exact McNemar test (A only / B only: episodes only one of the two reached):", ""]
        crow = [
            [c["suite"], short_label(c["policy_a"]), short_label(c["policy_b"]), str(c["n"]), str(c["a_only"]),
             str(c["b_only"]), f"{c['p_value']:.3g}"]
            for c in comparisons
        ]  # fmt: skip
        lines += [*_table(["suite", "A", "B", "n", "A only", "B only", "p-value"], crow), ""]
    notes = [policy for policy, v in (cfg.get("policy_env_versions") or {}).items() if v == 0]
    if notes:
        names = ", ".join(short_label(p) for p in notes)
        lines += [f"{names} run on `RantzerNav-v0` (the version in the checkpoint's JSON), on the same episodes.", ""]
    return lines


def robot_label(doc: dict[str, Any], spec: str) -> str:
    """A policy's row label: :func:`short_label`, with the robot of a run that is not the holonomic one."""
    kinematics = (doc["config"].get("env_args") or {}).get("kinematics")
    label = short_label(spec)
    return label if kinematics in (None, "holonomic") or spec.startswith("sb3:") else f"{label} ({kinematics})"


def summary_table(docs: Sequence[dict[str, Any]], env: str = "nav") -> list[str]:
    """Success rate per policy and suite of the ``env`` runs (``nav`` or ``formation``) with its interval
    (``k/n`` for suites of at most 5 episodes: the 3 paper scenes)."""
    nav = [d for d in docs if (d["config"].get("env") or "nav") == env]
    suites: list[tuple[str, int]] = []
    policies: list[str] = []
    cell: dict[tuple[str, str], str] = {}
    for doc in nav:
        for suite in doc["suites"]:
            n = doc["suites"][suite].get("episodes")
            if suite not in [s for s, _ in suites]:
                suites.append((suite, int(n) if n is not None else 0))
        for spec, per_suite in doc["results"].items():
            label = robot_label(doc, spec)
            if label not in policies:
                policies.append(label)
            for suite, s in per_suite.items():
                rate = s["success_rate"]
                cell[(label, suite)] = f"{rate['count']}/{rate['n']}" if rate["n"] <= 5 else _pct(rate)
    if not policies:
        return []
    header = ["policy", *(f"{s} ({n})" for s, n in suites)]
    rows = [[p, *(cell.get((p, s), "-") for s, _ in suites)] for p in policies]
    return _table(header, rows)


def summary_tables(docs: Sequence[dict[str, Any]]) -> list[str]:
    """The README's summary: the navigation table, then the formation one (when a formation run is given)."""
    formation = summary_table(docs, "formation")
    return summary_table(docs) + (["", *formation] if formation else [])


def render(docs: Sequence[dict[str, Any]], *, commit: str | None) -> str:
    """The whole page."""
    versions = sorted({str(d.get("rantzer_envs_version")) for d in docs})
    made = f"rantzer_envs {', '.join(versions)}" + (f", commit `{commit}`" if commit else "")
    lines = [
        "# Benchmark results",
        "",
        "<!-- generated by scripts/gen_results.py from rantzer bench outputs: do not edit by hand -->",
        "Regenerate this page and the README's summary table with one command (it runs every bench below, one",
        "worker each: CPU minutes; `--from DIR ...` reads the `results.json` of runs made already instead):",
        "",
        "```bash",
        "python scripts/gen_results.py",
        "```",
        "",
        f"These tables are from real runs ({made}). Rates carry Wilson 95% intervals; outcomes (`success`,",
        "`collision`, `stalled`, `timeout`) and columns are defined in [bench.md](bench.md). Every policy of a run",
        "plays the same seeded episodes (evaluation seed 0), so the McNemar tests compare paired successes. The",
        "learned policies are the shipped checkpoints ([baselines/README.md](../baselines/README.md)).",
        "",
        "Success per policy and suite (the README's summary):",
        "",
        *summary_tables(docs),
        "",
    ]
    present = {s for d in docs for s in d["suites"]}
    present |= {"formation" for d in docs if d["config"].get("env") == "formation"}
    present |= {"unicycle" for d in docs if (d["config"].get("env_args") or {}).get("kinematics") == "unicycle"}
    missing = [name for name, _ in RUNS if name not in present]
    if missing:
        names = ", ".join(missing)
        lines += [f"Not in this page (no run given): {names}; `python scripts/gen_results.py` runs them.", ""]
    for doc in docs:
        lines += run_section(doc)
    text = "\n".join(lines).rstrip() + "\n"
    hit = MACHINE_PATH.search(text)
    if hit:
        line = text[: hit.start()].count("\n") + 1
        raise ValueError(f"results page line {line}: names a machine path ({hit.group(0)!r}); show it relative")
    return text


def replace_summary(readme: str, table: Sequence[str]) -> str:
    """``readme`` with the lines between the summary markers replaced by ``table``."""
    if SUMMARY_BEGIN not in readme or SUMMARY_END not in readme:
        raise ValueError(f"README.md: has no {SUMMARY_BEGIN!r} ... {SUMMARY_END!r} block")
    head, rest = readme.split(SUMMARY_BEGIN, 1)
    _, tail = rest.split(SUMMARY_END, 1)
    return head + SUMMARY_BEGIN + "\n" + "\n".join(table) + "\n" + SUMMARY_END + tail


def git_commit() -> str | None:
    """``git describe --always --dirty`` of the checkout, or None outside a git checkout."""
    try:
        done = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True, text=True)
    except OSError:
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def main(argv: list[str] | None = None) -> int:
    """Write the page (and the README's summary); returns the exit code (2 on bad input, one line)."""
    args = build_parser().parse_args(argv)
    commit = args.commit
    try:
        if args.inputs is None:
            commit = commit or git_commit()
            with tempfile.TemporaryDirectory(prefix="rantzer-results-") as tmp:
                work = args.work or Path(tmp)
                docs = [load(p) for p in run_benches(work)]
        else:
            docs = [load(p) for p in args.inputs]
        page = render(docs, commit=commit)
        if args.readme:
            updated = replace_summary(README.read_text(encoding="utf-8"), summary_tables(docs))
    except ValueError as exc:
        print(f"gen_results.py: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(page, encoding="utf-8")
    print(f"gen_results: wrote {args.out} ({datetime.date.today().isoformat()})")
    if args.readme:
        README.write_text(updated, encoding="utf-8")
        print(f"gen_results: rewrote the summary table of {README.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
