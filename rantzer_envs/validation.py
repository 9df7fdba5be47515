"""Scalar validators shared by every config and scene type: each returns the clean value or raises ``ValueError``.

The messages name the field, the value and the rule (``"dt=-1: must be > 0"``). This module imports nothing
from the package (numpy only), so any layer - the math core included - can use it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TypeVar

import numpy as np

_D = TypeVar("_D")


def is_int(value: object) -> bool:
    """Whether ``value`` is an integer (Python or numpy), booleans excluded."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number (Python or numpy integer or float), booleans excluded."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def as_int(value: object, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer (not a boolean), optionally within ``[minimum, maximum]``."""
    if not is_int(value):
        raise ValueError(f"{name}={value!r}: must be an integer")
    out = int(value)  # type: ignore[call-overload]
    if minimum is not None and out < minimum:
        raise ValueError(f"{name}={value!r}: must be an integer >= {minimum}")
    if maximum is not None and out > maximum:
        raise ValueError(f"{name}={value!r}: must be an integer <= {maximum}")
    return out


def as_real(value: object, name: str, *, minimum: float | None = None, strict: bool = False) -> float:
    """A finite real number, optionally ``>= minimum`` (``> minimum`` with ``strict``)."""
    if not is_real(value):
        raise ValueError(f"{name}={value!r}: must be a real number")
    out = float(value)  # type: ignore[arg-type]
    if not math.isfinite(out):
        raise ValueError(f"{name}={value!r}: must be finite")
    if minimum is not None and (out <= minimum if strict else out < minimum):
        raise ValueError(f"{name}={value!r}: must be {'>' if strict else '>='} {minimum}")
    return out


def coerce_dataclass(cls: type[_D], value: object, name: str) -> _D:
    """``value`` itself if it is a ``cls``, else ``cls(**value)`` from a mapping of some of its fields.

    Anything else, or a key that is not a field, raises ``ValueError`` naming ``name`` and the allowed keys.
    """
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"{name}={value!r}: must be a mapping or {cls.__name__}")
    allowed = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise ValueError(f"{name}: unknown key(s) {unknown}; allowed keys are {sorted(allowed)}")
    return cls(**value)
