"""argparse pieces shared by the ``rantzer`` subcommands: the one-line-error parser, the standalone runner
(``python -m ...``) and value types that parse one option value or raise ``argparse.ArgumentTypeError``
(argparse then exits 2 with one line naming the option). A leaf: it imports nothing of the package, so every
layer's command line can use it (the dispatcher ``rantzer_envs.cli`` sits above them all)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import NoReturn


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


def _int_at_least(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= {minimum}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    return _int_at_least(text, 0)
