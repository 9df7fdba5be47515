"""The named observation layout of the formation env: field -> slice, encode and decode."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class LocalObservation(NamedTuple):
    """One or many agents' observations in physical units (leading axes ``...`` = batch).

    Attributes
    ----------
    errors : ndarray, shape (..., D, 2)
        ``q_i - q_j - c_ij`` for the neighbours ``j in N_i`` (0 in padded slots), length units.
    neighbour_valid : ndarray, shape (..., D)
    sensed : ndarray, shape (..., K, 2)
        ``q_j - q_i`` for the sensed robots ``j in M_i``, nearest first (0 in empty slots), length units.
    sensed_valid : ndarray, shape (..., K)
    """

    errors: FloatArray
    neighbour_valid: BoolArray
    sensed: FloatArray
    sensed_valid: BoolArray


def field_slices(sizes: dict[str, int]) -> dict[str, slice]:
    """Consecutive slices of an observation vector, one per field of ``sizes`` (name -> length), in order."""
    out: dict[str, slice] = {}
    start = 0
    for name, size in sizes.items():
        out[name] = slice(start, start + size)
        start += size
    return out


@dataclass(frozen=True)
class FormationObsLayout:
    """Observation vector layout: ``[errors (2D), neighbour_valid (D), sensed (2K), sensed_valid (K)]``.

    Lengths are stored divided by ``length_scale``; :meth:`decode` multiplies them back.

    Parameters
    ----------
    max_degree : int
        ``D``, neighbour slots.
    max_sensed : int
        ``K``, sensed-robot slots.
    length_scale : float
        Length unit of the stored lengths.
    sensing_range : float
        Bound of the stored sensed coordinates (``|q_j - q_i| <= sensing_range``).
    """

    max_degree: int
    max_sensed: int
    length_scale: float
    sensing_range: float
    slices: dict[str, slice] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        d, k = self.max_degree, self.max_sensed
        sizes = {"errors": 2 * d, "neighbour_valid": d, "sensed": 2 * k, "sensed_valid": k}
        object.__setattr__(self, "slices", field_slices(sizes))

    @property
    def size(self) -> int:
        """Length of one observation vector."""
        return 3 * (self.max_degree + self.max_sensed)

    def bounds(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``(low, high)`` of the observation Box, float32, shape ``(size,)``.

        Errors are unbounded; flags lie in ``[0, 1]``; sensed coordinates in ``[-s, s] / length_scale``
        (widened by 1e-5 relative for float32 rounding).
        """
        low = np.full(self.size, -np.inf, dtype=np.float32)
        high = np.full(self.size, np.inf, dtype=np.float32)
        reach = np.float32(self.sensing_range / self.length_scale * (1 + 1e-5))
        low[self.slices["sensed"]], high[self.slices["sensed"]] = -reach, reach
        for flag in ("neighbour_valid", "sensed_valid"):
            low[self.slices[flag]], high[self.slices[flag]] = 0.0, 1.0
        return low, high

    def encode(
        self, errors: FloatArray, neighbour_valid: BoolArray, sensed: FloatArray, sensed_valid: BoolArray
    ) -> NDArray[np.float32]:
        """Stack per-robot fields ``(N, D, 2), (N, D), (N, K, 2), (N, K)`` into ``(N, size)`` float32."""
        n = errors.shape[0]
        out = np.empty((n, self.size), dtype=np.float32)
        scale = 1.0 / self.length_scale
        out[:, self.slices["errors"]] = errors.reshape(n, -1) * scale
        out[:, self.slices["neighbour_valid"]] = neighbour_valid
        out[:, self.slices["sensed"]] = sensed.reshape(n, -1) * scale
        out[:, self.slices["sensed_valid"]] = sensed_valid
        return out

    def decode(self, obs: NDArray[np.floating]) -> LocalObservation:
        """Split observations ``(..., size)`` into a :class:`LocalObservation` in length units (float64)."""
        o = np.asarray(obs, dtype=np.float64)
        if o.shape[-1:] != (self.size,):
            raise ValueError(f"obs: last axis has length {o.shape[-1:]}, the layout needs {self.size}")
        lead = o.shape[:-1]
        s = self.slices
        return LocalObservation(
            errors=o[..., s["errors"]].reshape(*lead, self.max_degree, 2) * self.length_scale,
            neighbour_valid=o[..., s["neighbour_valid"]] > 0.5,
            sensed=o[..., s["sensed"]].reshape(*lead, self.max_sensed, 2) * self.length_scale,
            sensed_valid=o[..., s["sensed_valid"]] > 0.5,
        )
