"""The ``rantzer`` console script: a small dispatcher over subcommand modules.

Each module in :data:`SUBCOMMANDS` exposes ``add_parser(subparsers)`` (which registers its parser with
``subparsers.add_parser(name, ...)``) and ``run(args) -> int``. Adding a subcommand is one line here.
Input errors (``ValueError`` from the library, or argparse's own) print one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable
from typing import NoReturn

#: Modules providing a subcommand.
SUBCOMMANDS: tuple[str, ...] = ("rantzer_envs.audit.cli", "rantzer_envs.bench.cli", "rantzer_envs.datasets.cli")


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one stderr line and exit code 2 (no usage block)."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {' '.join(message.split())}", file=sys.stderr)
        sys.exit(2)


def report_error(prog: str, exc: ValueError) -> int:
    """Print ``exc`` as one stderr line prefixed by ``prog``; returns the exit code 2."""
    print(f"{prog}: error: {' '.join(str(exc).split())}", file=sys.stderr)
    return 2


def run_standalone(
    prog: str,
    description: str | None,
    add_arguments: Callable[[argparse.ArgumentParser], None],
    run: Callable[[argparse.Namespace], int],
    argv: list[str] | None = None,
) -> int:
    """One subcommand without the dispatcher (``python -m ...``), with the same one-line errors and exit 2."""
    parser = OneLineParser(prog=prog, description=description)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return int(run(args))
    except ValueError as exc:
        return report_error(prog, exc)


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
