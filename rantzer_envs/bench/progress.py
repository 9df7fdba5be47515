"""A rich progress bar on stderr counting finished episodes (a no-op when disabled)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator


@contextlib.contextmanager
def progress_bar(total: int, *, disable: bool = False) -> Iterator[Callable[[int], None]]:
    """Yield ``tick(n)``, which advances the bar by ``n`` episodes; nothing is drawn when ``disable``."""
    if disable:
        yield lambda _n: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    columns = (TextColumn("episodes"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("episodes", total=total)
        yield lambda n: bar.advance(task, n)
