"""The repulsive profile r(beta) with its C^2 quintic bridge (docs/theory.md, "The repulsive profile").

.. math::

    r(\\beta) = k_r/\\beta \\; (0 < \\beta \\le c), \\quad \\pi(\\beta) \\; (c < \\beta < d),
    \\quad 0 \\; (\\beta \\ge d)

``pi`` is the unique quintic meeting the six C^2 conditions at ``c`` and ``d`` (the paper's quartic
cannot: docs/theory.md, "The repulsive profile"). It is strictly decreasing on ``(c, d)`` iff ``c/d >= 1/6``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.validation import is_real

FloatArray = NDArray[np.float64]

#: ``beta`` is floored here before ``1/beta**3`` so derivatives stay finite in float64.  The floor is
#: far below the float64 resolution of ``beta = |q - q_o|^2 - r_o^2`` for any sane scene scale.
BETA_FLOOR = 1e-90

#: Smallest admissible ``c/d`` (docs/theory.md, "The repulsive profile"): below it the quintic bridge is not monotone.
MIN_C_OVER_D = 1.0 / 6.0


def quintic_coefficients(k_r: float, c: float, d: float) -> FloatArray:
    """Coefficients ``a_0..a_5`` of ``pi`` in the shifted variable ``t = (beta - c) / (d - c)``.

    Solves the 6x6 linear system of the C^2 conditions (docs/theory.md, "The repulsive profile")::

        pi(c) = k_r/c, pi'(c) = -k_r/c^2, pi''(c) = 2 k_r/c^3, pi(d) = pi'(d) = pi''(d) = 0.

    Returns
    -------
    ndarray, shape (6,)
        ``pi(beta) = sum_i a_i t^i``.
    """
    h = d - c
    rows = []
    rhs = []
    for t, values in ((0.0, (k_r / c, -k_r / c**2, 2 * k_r / c**3)), (1.0, (0.0, 0.0, 0.0))):
        for order, value in enumerate(values):
            row = np.zeros(6)
            for i in range(order, 6):
                coeff = 1.0
                for m in range(order):
                    coeff *= i - m
                row[i] = coeff * t ** (i - order)
            rows.append(row)
            rhs.append(value * h**order)
    return np.linalg.solve(np.array(rows), np.array(rhs))


@dataclass(frozen=True)
class RepulsiveProfile:
    """The repulsive profile ``r(beta)`` of docs/theory.md, "The repulsive profile", validated at construction.

    Parameters
    ----------
    k_r : float
        Repulsive gain, ``> 0`` (units: potential x squared length).
    c : float
        End of the ``k_r/beta`` branch, a threshold on ``beta`` (squared length), ``0 < c < d``.
    d : float
        Repulsion switches off at ``beta = d`` (squared length), ``c/d >= 1/6``.
    """

    k_r: float
    c: float
    d: float
    _coeffs: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("k_r", "c", "d"):
            value = getattr(self, name)
            if not is_real(value):
                raise ValueError(f"repulsion.{name}={value!r}: must be a real number")
            if not np.isfinite(value):
                raise ValueError(f"repulsion.{name}={value!r}: must be finite")
            object.__setattr__(self, name, float(value))
        if self.k_r <= 0:
            raise ValueError(f"repulsion.k_r={self.k_r!r}: must be > 0")
        if self.c <= 0:
            raise ValueError(f"repulsion.c={self.c!r}: must be > 0")
        if self.d <= self.c:
            raise ValueError(f"repulsion.d={self.d!r}: must be > c={self.c!r}")
        if self.c / self.d < MIN_C_OVER_D * (1 - 1e-12):
            raise ValueError(
                f"repulsion.c={self.c!r}: c/d={self.c / self.d:.6g} must be >= 1/6, "
                "or the quintic bridge is not decreasing on (c, d) (docs/theory.md, 'The repulsive profile')"
            )
        object.__setattr__(self, "_coeffs", quintic_coefficients(self.k_r, self.c, self.d))

    def _bridge(self, beta: FloatArray, order: int) -> FloatArray:
        """``d^order pi / d beta^order`` by Horner's rule in ``t``."""
        h = self.d - self.c
        t = (beta - self.c) / h
        coeffs = self._coeffs
        for _ in range(order):
            coeffs = coeffs[1:] * np.arange(1, len(coeffs))
        out = np.zeros_like(t)
        for a in coeffs[::-1]:
            out = out * t + a
        return out / h**order

    def evaluate(self, beta: ArrayLike, order: int = 0) -> FloatArray:
        """``r``, ``r'`` or ``r''`` (``order`` 0, 1, 2) at ``beta`` of any shape.

        ``beta <= 0`` (inside an obstacle) gives ``+inf`` for ``r`` and ``nan`` for derivatives.
        """
        b = np.asarray(beta, dtype=np.float64)
        inner = (b > 0) & (b <= self.c)
        middle = (b > self.c) & (b < self.d)
        bf = np.maximum(b, BETA_FLOOR)
        if order == 0:
            branch = self.k_r / bf
        elif order == 1:
            branch = -self.k_r / bf / bf
        elif order == 2:
            branch = 2.0 * self.k_r / bf / bf / bf
        else:
            raise ValueError(f"order={order!r}: must be 0, 1 or 2")
        out = np.where(inner, branch, 0.0)
        # the bridge is evaluated on beta clipped to [c, d] only: far-away or infinite beta would
        # overflow its powers (and the np.where discards those entries anyway)
        out = np.where(middle, self._bridge(np.clip(b, self.c, self.d), order), out)
        inside = np.inf if order == 0 else np.nan
        return np.where(b > 0, out, inside)

    def value(self, beta: ArrayLike) -> FloatArray:
        """``r(beta)``, same shape as ``beta``."""
        return self.evaluate(beta, 0)

    def d1(self, beta: ArrayLike) -> FloatArray:
        """``r'(beta)``, same shape as ``beta``."""
        return self.evaluate(beta, 1)

    def d2(self, beta: ArrayLike) -> FloatArray:
        """``r''(beta)``, same shape as ``beta``."""
        return self.evaluate(beta, 2)

    def zone_radius(self, radius: ArrayLike) -> FloatArray:
        """Centre distance at which repulsion from a disc of ``radius`` switches off: ``sqrt(d + R^2)``."""
        return np.sqrt(self.d + np.asarray(radius, dtype=np.float64) ** 2)

    def trace_gap(self, radius: float) -> float:
        """``max_{beta in (c, d]} -pi'(beta) - (beta + R^2) pi''(beta)`` (docs/theory.md, "The gain bounds"), exactly.

        The objective is a quartic in ``beta``; its maximum is taken over the interval ends and the
        real roots of its derivative in ``(c, d)``.
        """
        p = np.polynomial.Polynomial(self._coeffs, domain=[self.c, self.d], window=[0, 1]).convert()
        objective = -p.deriv(1) - np.polynomial.Polynomial([radius**2, 1.0]) * p.deriv(2)
        candidates = [self.c, self.d]
        for root in np.asarray(objective.deriv().roots(), dtype=np.complex128):
            if abs(root.imag) < 1e-9 and self.c < float(root.real) < self.d:
                candidates.append(float(root.real))
        return float(max(objective(np.array(candidates))))
