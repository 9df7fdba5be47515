"""``rantzer bench``: compare policies on seeded, paired scenario suites (see ``docs/bench.md``).

With no arguments: the paper suite and 200 random episodes, policies ``analytic:paper``,
``analytic:safe`` and the shipped PPO checkpoint when ``baselines/models/ppo-RantzerNav-v0.zip``
exists; the table is printed and the outputs go to ``./rantzer-out/``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

DEFAULT_EPISODES = 200
DEFAULT_OUT = "rantzer-out"


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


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
        help="analytic:paper | analytic:paper=F | analytic:safe | analytic:k=K | analytic:k_f=K | "
        "sb3:ALGO:PATH.zip | random | zero | module:callable (repeatable; SB3 zips are pickles: "
        "load only files you trust)",
    )
    p.add_argument("--suite", action="append", choices=("paper", "random", "preset"), help="repeatable")
    p.add_argument("--scene", action="append", metavar="FILE", help="a scene file (repeatable): suite files")
    p.add_argument(
        "--episodes",
        type=_positive_int,
        default=None,
        metavar="N",
        help=f"random episodes (and seeded starts of a scene file without one); default {DEFAULT_EPISODES}",
    )
    p.add_argument("--seed", type=int, default=None, metavar="S", help="first evaluation seed (>= 1000000)")
    p.add_argument("--env", choices=("nav", "formation"), default="nav")
    p.add_argument("--formation", metavar="PRESET", help="formation preset or file (with --env formation)")
    p.add_argument(
        "--env-arg",
        action="append",
        metavar="KEY=VALUE",
        help="an env keyword argument (repeatable), e.g. dt=0.05; VALUE is read as a YAML scalar or mapping",
    )
    p.add_argument("--max-steps", type=_positive_int, default=None, metavar="N", help="episode step budget")
    p.add_argument("--stall-speed", type=_non_negative_float, default=None, metavar="V")
    p.add_argument("--stall-window", type=_positive_int, default=None, metavar="STEPS")
    p.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        metavar="N",
        help="processes (or Ray CPUs); default: the CPU count, at most 8 (results do not depend on it)",
    )
    p.add_argument("--backend", choices=("process", "ray"), default="process")
    p.add_argument("--address", default=None, metavar="ADDR", help="Ray cluster address (with --backend ray)")
    p.add_argument("--chunk", type=_positive_int, default=None, metavar="N", help="episodes per job")
    p.add_argument("--sweep-gain", default=None, metavar="LO:HI:N", help="sweep k_a / (M m1) over N gains")
    p.add_argument("--plot-episodes", type=int, default=3, metavar="K", help="random episodes plotted")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output directory (./{DEFAULT_OUT})")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table; print the output path")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; ``ValueError`` on bad input (the dispatcher prints it and exits 2)."""
    from rantzer_envs.bench.plan import build_plan, execute

    started = time.perf_counter()
    plan = build_plan(args)
    out = Path(args.out)
    execute(plan, out, quiet=bool(args.quiet), started=started)
    print(f"rantzer bench: wrote {out.resolve()}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m rantzer_envs.bench``: the same command without the dispatcher."""
    from rantzer_envs.cli import OneLineParser

    parser = OneLineParser(prog="rantzer bench", description=__doc__)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except ValueError as exc:
        print(f"rantzer bench: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
