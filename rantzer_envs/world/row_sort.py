"""Row-wise stable sorts of short float rows (sensing's nearest-first order), faster than numpy's ``argsort``.

A stable ``argsort`` along short rows (8-64 columns) is slow in numpy. Instead the column index is packed into
the lowest mantissa bits of the (non-negative) float64 keys, whose bit patterns sort like the floats, and the
integers are sorted; rows where dropping those bits could have reordered keys are sorted by ``argsort``
exactly, so every function returns the order of a stable ``argsort`` (ties by column).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _packed_sort(key: FloatArray) -> tuple[NDArray[np.uint64], np.uint64, IntArray]:
    """Sort the rows of non-negative float64 keys ``(B, C)`` with the column index packed into the lowest
    mantissa bits: the sorted packed integers, the mask ``low`` of those bits and the sorted columns."""
    bits = (key.shape[1] - 1).bit_length()
    low = np.uint64((1 << bits) - 1)
    packed = key.view(np.uint64) & ~low
    packed |= np.arange(key.shape[1], dtype=np.uint64)
    packed.sort(axis=1)
    return packed, low, (packed & low).view(np.int64)


def nearest_columns(key: FloatArray) -> IntArray:
    """Column indices ``(B, C)`` sorting each row of ``key`` ``(B, C)`` ascending, ties by column (the order of a
    stable ``argsort``; rows the packed sort may have reordered, and inputs with negative keys, use ``argsort``)."""
    n, c = key.shape
    key = np.ascontiguousarray(key, dtype=np.float64)
    if c <= 1:
        return np.zeros((n, c), dtype=np.int64)
    if key.min() < 0.0:
        return np.argsort(key, axis=1, kind="stable").astype(np.int64)
    base = (np.arange(n) * c)[:, None]
    cols = _packed_sort(key)[2]
    ks = key.ravel()[cols + base]
    bad = ks[:, 1:] < ks[:, :-1]
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        cols[rows] = np.argsort(key[rows], axis=1, kind="stable")
    return cols


def nearest_first(key: FloatArray) -> NDArray[np.intp]:
    """Flat indices into ``key.ravel()`` sorting each row of ``key`` ``(B, C)`` ascending, ties by column
    (:func:`nearest_columns` plus the row offsets)."""
    n, c = key.shape
    return nearest_columns(key) + (np.arange(n) * c)[:, None]


def first_columns(key: FloatArray, count: IntArray) -> IntArray:
    """Column indices ``(B, C)`` whose first ``count[b]`` entries in row ``b`` are those of a stable
    ``argsort`` of ``key`` ``(B, C)`` (the ``count[b]`` smallest keys, ascending, ties by column).

    Truncating the keys to the bits above the packed column keeps their order (``a < b`` gives
    ``trunc(a) <= trunc(b)``), so where the first ``count[b] + 1`` sorted truncations are distinct, the first
    ``count[b]`` columns are exact; rows where two adjacent ones among them agree (close or equal keys) are
    re-sorted by ``argsort``. The columns after the first ``count[b]`` come in some order (the consumers only ask
    which of them are in range).
    """
    n, c = key.shape
    if c <= 1:
        return np.zeros((n, c), dtype=np.int64)
    if key.min() < 0.0:
        return np.argsort(key, axis=1, kind="stable").astype(np.int64)
    packed, low, cols = _packed_sort(key)
    tied = (packed[:, 1:] ^ packed[:, :-1]) <= low  # equal above the packed bits
    tied &= np.arange(c - 1) < count[:, None]  # pairs (j, j + 1), j < count: those in range and the edge
    if tied.any():
        rows = np.flatnonzero(tied.any(axis=1))
        cols[rows] = np.argsort(key[rows], axis=1, kind="stable")
    return cols
