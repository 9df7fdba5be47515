"""An optional progress bar for long audits: tqdm on stderr when it is installed, otherwise nothing.

tqdm comes with the ``train`` extra; a plain install audits without a bar. The bar appears only once
an audit has run for ``DELAY`` seconds, so short audits print nothing extra.
"""

from __future__ import annotations

import sys
from typing import Any

#: Seconds before the bar is drawn.
DELAY = 1.0


class AuditProgress:
    """Phases of an audit on one bar; ``enabled=False`` (or no tqdm) makes every call a no-op."""

    def __init__(self, phases: list[str], *, enabled: bool, stream: Any = None) -> None:
        self._bar: Any = None
        if not enabled or not phases:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        self._bar = tqdm(
            total=len(phases),
            desc=f"audit: {phases[0]}",
            file=sys.stderr if stream is None else stream,
            delay=DELAY,
            leave=False,
            bar_format="{desc} {bar} {n_fmt}/{total_fmt} [{elapsed}]",
        )
        self._phases = phases
        self._done = 0

    @property
    def active(self) -> bool:
        """True when a bar is shown (tqdm installed and enabled)."""
        return self._bar is not None

    def advance(self) -> None:
        """Mark the current phase done and name the next one."""
        if self._bar is None:
            return
        self._done += 1
        if self._done < len(self._phases):
            self._bar.set_description_str(f"audit: {self._phases[self._done]}", refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        """Remove the bar."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
