"""The array namespace ``xp`` for Python floats: the rules written once for arrays run on floats too.

A rule that needs ``sqrt``/``minimum``/``maximum`` takes the namespace ``xp``: :data:`SCALAR` for Python floats
(the single env's step, where a numpy call costs as much as the rule), ``numpy`` for arrays (the batched env).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any


def _minimum(a: float, b: float) -> float:
    return b if b < a else a  # builtin min(a, b) semantics; a Python function call costs a fifth of min's


def _maximum(a: float, b: float) -> float:
    return b if b > a else a


#: ``xp`` for Python floats: the three functions the rules need.
SCALAR: Any = SimpleNamespace(sqrt=math.sqrt, minimum=_minimum, maximum=_maximum)
