"""``rantzer bench``: compare policies on seeded, paired scenario suites (see ``docs/bench.md``).

With no arguments: the paper suite, 200 random episodes and 50 trap episodes (random scenes with a gap trap
certified by the auditor) on RantzerNav-v1, policies ``analytic:paper``, ``analytic:safe`` and the shipped PPO
checkpoints that exist: ``baselines/models/ppo-RantzerNav-v1.zip`` (from scratch) and
``baselines/models/ppo-RantzerNav-v0.zip`` (it runs on RantzerNav-v0, the version it was trained on, on the
same scenes and starts); the table is printed and the outputs go to ``./rantzer-out/``. With ``--env formation``:
the formation_v1 suites formation-random, -swap, -dense, -trap and -passage with analytic:paper, analytic:safe
and the shipped team policy ``baselines/models/ppo-formation-v1.zip`` when it exists.
A thin layer over the library call ``rantzer_envs.bench.run(BenchConfig(...))``.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from rantzer_envs.bench.config import DEFAULT_STALL_SPEED, DEFAULT_STALL_WINDOW, BenchConfig, check_env_arg
from rantzer_envs.bench.specs import DEFAULT_ENV_VERSION, ENV_VERSIONS
from rantzer_envs.bench.suites import suite_names
from rantzer_envs.cli_args import non_negative_int, positive_int

DEFAULT_OUT = "rantzer-out"


def _env_version(text: str) -> int:
    value = text[1:] if text[:1] in ("v", "V") else text
    if value not in tuple(str(v) for v in ENV_VERSIONS):
        raise argparse.ArgumentTypeError(f"{text!r} must be one of {', '.join(map(str, ENV_VERSIONS))}")
    return int(value)


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return value


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``bench`` on the ``rantzer`` dispatcher; ``run`` is its ``func``."""
    p = subparsers.add_parser(
        "bench",
        help="compare learned and analytic policies on seeded, paired scenario suites",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``rantzer bench`` (shared with ``python -m rantzer_envs.bench``)."""
    p.add_argument(
        "--policy",
        action="append",
        metavar="SPEC",
        help="analytic:paper | analytic:paper=F | analytic:safe | analytic:k=K | analytic:k_f=K "
        "(navigation suffixes :flow|:euler and :gradient|:rescaled) | sb3:ALGO:PATH.zip | random | zero | "
        "module:callable (repeatable; SB3 zips are pickles: load only files you trust)",
    )
    p.add_argument("--suite", action="append", choices=suite_names(), help="repeatable")
    p.add_argument("--scene", action="append", metavar="FILE", help="a scene file (repeatable): suite files")
    p.add_argument(
        "--episodes",
        type=positive_int,
        default=None,
        metavar="N",
        help="episodes of every counted suite (random, trap, dense, forest; seeded starts of a scene file "
        "without one); default: each suite's own (random 200, trap 50, dense 100, forest 20)",
    )
    p.add_argument(
        "--seed",
        type=non_negative_int,
        default=None,
        metavar="S",
        help="evaluation seed, any integer >= 0 (default 0); evaluation episodes never use training seeds",
    )
    p.add_argument("--env", choices=("nav", "formation"), default="nav")
    p.add_argument(
        "--env-version",
        type=_env_version,
        default=None,
        metavar="0|1",
        help=f"env version (RantzerNav-v0|v1, formation_v0|v1) of the analytic, random, zero and module policies "
        f"(default {DEFAULT_ENV_VERSION}); an sb3 checkpoint runs on the version in its metadata JSON (navigation: "
        "else the one its observation shape fits), else this one; a policy skips the suites of the other version",
    )
    p.add_argument(
        "--formation",
        metavar="PRESET",
        help="formation preset or file of the formation_v0 suites preset and random (with --env formation; "
        "implies --env-version 0)",
    )
    p.add_argument(
        "--env-arg",
        action="append",
        metavar="KEY=VALUE",
        help="an env keyword argument (repeatable), e.g. dt=0.05; VALUE is read as a YAML scalar or mapping",
    )
    p.add_argument("--max-steps", type=positive_int, default=None, metavar="N", help="episode step budget")
    p.add_argument("--stall-speed", type=_non_negative_float, default=None, metavar="V")
    p.add_argument("--stall-window", type=positive_int, default=None, metavar="STEPS")
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        metavar="N",
        help="processes (or Ray CPUs); default: the CPU count, at most 8 (results do not depend on it)",
    )
    p.add_argument("--backend", choices=("process", "ray"), default="process")
    p.add_argument("--address", default=None, metavar="ADDR", help="Ray cluster address (with --backend ray)")
    p.add_argument("--chunk", type=positive_int, default=None, metavar="N", help="episodes per job")
    p.add_argument("--sweep-gain", default=None, metavar="LO:HI:N", help="sweep k_a / (M m1) over N gains")
    p.add_argument("--plot-episodes", type=non_negative_int, default=3, metavar="K", help="random episodes plotted")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output directory (./{DEFAULT_OUT})")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table; print the output path")


def parse_env_args(items: list[str] | None) -> dict[str, Any]:
    """``KEY=VALUE`` strings to env keyword arguments (values by ``yaml.safe_load``)."""
    import yaml

    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValueError(f"--env-arg {item!r}: must be KEY=VALUE, e.g. dt=0.05")
        check_env_arg(key, f"--env-arg {item!r}")
        try:
            out[key] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f"--env-arg {item!r}: VALUE is not valid YAML") from None
    return out


def config_from_args(args: argparse.Namespace) -> BenchConfig:
    """The :class:`BenchConfig` of parsed ``rantzer bench`` options."""
    return BenchConfig(
        env=args.env,
        env_version=args.env_version,
        suites=args.suite,
        scene_files=tuple(args.scene or ()),
        formation=args.formation,
        policies=args.policy,
        episodes=args.episodes,
        seed=0 if args.seed is None else args.seed,
        max_steps=args.max_steps,
        stall_speed=DEFAULT_STALL_SPEED if args.stall_speed is None else args.stall_speed,
        stall_window=DEFAULT_STALL_WINDOW if args.stall_window is None else args.stall_window,
        env_args=parse_env_args(args.env_arg),
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        chunk=args.chunk,
        sweep_gain=args.sweep_gain,
        plot_episodes=args.plot_episodes,
        plots=not args.no_plots,
    )


@contextlib.contextmanager
def _progress_bar(enabled: bool) -> Iterator[tuple[Callable[[int], None], Callable[[int], None]]]:
    """``(on_start, tick)`` of a rich progress bar on stderr (no-ops when disabled or without rich)."""
    try:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    except ImportError:
        enabled = False
    if not enabled:
        yield (lambda _n: None), (lambda _n: None)
        return
    columns = (TextColumn("episodes"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("episodes", total=None)

        def start(total: int) -> None:
            bar.update(task, total=total, visible=total >= 50)

        yield start, lambda n: bar.advance(task, n)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; ``ValueError`` on bad input (the dispatcher prints it and exits 2)."""
    from rantzer_envs.bench.execute import run as run_bench
    from rantzer_envs.bench.report import print_table

    config = config_from_args(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r}: exists and is not a directory")
    with _progress_bar(not args.quiet and sys.stderr.isatty()) as (on_start, tick):
        results = run_bench(config, out=out, progress=tick, on_start=on_start)
    for note in results.notes:
        print(f"rantzer bench: {note}", file=sys.stderr)
    if not args.quiet:
        print_table(results.document)
    print(f"rantzer bench: wrote {out.resolve()}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m rantzer_envs.bench``: the same command without the dispatcher."""
    from rantzer_envs.cli_args import run_standalone

    return run_standalone("rantzer bench", __doc__, add_arguments, run, argv)
