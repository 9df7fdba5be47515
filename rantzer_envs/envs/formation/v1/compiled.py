"""The one place formation_v1 chooses compiled (numba) code: the batched step's kernels.

:func:`compiled_kernels` is None where numba cannot be imported; the numpy kernels then give the same results.
"""

from __future__ import annotations

from types import ModuleType

from rantzer_envs.envs.nav.vector_fast import resolve_kernels as _resolve


def compiled_kernels() -> ModuleType | None:
    """:mod:`~rantzer_envs.envs.formation.v1.fast_kernels` (the compiled step), or None without numba."""
    try:
        from rantzer_envs.envs.formation.v1 import fast_kernels
    except ImportError:
        return None
    return fast_kernels


def resolve_kernels(kernels: object) -> str:
    """``"numba"`` or ``"numpy"`` for the ``kernels`` argument (``"auto"``: numba when it imports), as the
    navigation env chooses (:func:`~rantzer_envs.envs.nav.vector_fast.resolve_kernels`); ``ValueError`` for any
    other value, and for ``"numba"`` without numba."""
    return _resolve(kernels, compiled_kernels)
