"""The one place the navigation envs choose compiled (numba) code: the batched step's kernels and the episode
sampler's twin. Each is None where numba cannot be imported; the numpy code then gives the same results."""

from __future__ import annotations

from types import ModuleType

from rantzer_envs.scenes.sampling import EndSearch, FreeSearch, Placer


def compiled_kernels() -> ModuleType | None:
    """:mod:`~rantzer_envs.envs.nav.fast_kernels` (the batched step), or None when numba cannot be imported."""
    try:
        from rantzer_envs.envs.nav import fast_kernels
    except ImportError:
        return None
    return fast_kernels


def compiled_placer() -> Placer | None:
    """The compiled twin of :func:`~rantzer_envs.scenes.sampling.place_discs`
    (:mod:`rantzer_envs.scenes.sampling_kernels`), or None when numba cannot be imported."""
    try:
        from rantzer_envs.scenes.sampling_kernels import place_discs_compiled
    except ImportError:
        return None
    return place_discs_compiled


def compiled_search() -> EndSearch | None:
    """The compiled first round of the episode sampler's goal and start search
    (:func:`rantzer_envs.scenes.sampling_kernels.first_ends_compiled`), or None when numba cannot be imported."""
    try:
        from rantzer_envs.scenes.sampling_kernels import first_ends_compiled
    except ImportError:
        return None
    return first_ends_compiled


def compiled_free_search() -> FreeSearch | None:
    """The compiled free-point test of :func:`~rantzer_envs.scenes.sampling.draw_free_points`
    (:func:`rantzer_envs.scenes.sampling_kernels.first_free_compiled`), or None when numba cannot be imported."""
    try:
        from rantzer_envs.scenes.sampling_kernels import first_free_compiled
    except ImportError:
        return None
    return first_free_compiled
