"""Import Minari on demand: it is the optional ``datasets`` extra, never imported by ``import rantzer_envs``."""

from __future__ import annotations

from types import ModuleType

#: The extra that installs Minari (with h5py and the ``create`` dependencies ``DataCollector`` needs).
EXTRA_HINT = "pip install 'rantzer-envs[datasets]'"


class MissingExtraError(ImportError):
    """Minari (or a dependency of its ``DataCollector``) is not installed; the message names the extra."""


def require_minari() -> ModuleType:
    """The ``minari`` module, or :class:`MissingExtraError` with a one-line message naming the extra."""
    try:
        import jax.tree_util  # noqa: F401  (minari's DataCollector imports it at each step)
        import minari
    except ImportError as exc:
        raise MissingExtraError(
            f"offline datasets need Minari ({exc.name or exc} is not installed): {EXTRA_HINT}"
        ) from None
    return minari
