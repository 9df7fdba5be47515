"""The ``rantzer`` console script: a small dispatcher over subcommand modules.

Each module in :data:`SUBCOMMANDS` exposes ``add_parser(subparsers)`` (which registers its parser with
``subparsers.add_parser(name, ...)``) and ``run(args) -> int``. Adding a subcommand is one line here.
Input errors (``ValueError`` from the library, or argparse's own) print one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rantzer_envs.cli_args import OneLineParser, report_error, run_standalone

__all__ = ["SUBCOMMANDS", "OneLineParser", "build_parser", "main", "report_error", "run_standalone"]

#: Modules providing a subcommand.
SUBCOMMANDS: tuple[str, ...] = ("rantzer_envs.audit.cli", "rantzer_envs.bench.cli", "rantzer_envs.datasets.cli")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered."""
    parser = OneLineParser(prog="rantzer", description="rantzer_envs command line tools")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        module = importlib.import_module(name)
        before = set(subparsers.choices)
        module.add_parser(subparsers)
        for command in set(subparsers.choices) - before:
            subparsers.choices[command].set_defaults(func=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen subcommand; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ValueError as exc:
        return report_error(f"rantzer {args.command}", exc)


if __name__ == "__main__":
    sys.exit(main())
