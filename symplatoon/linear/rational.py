"""Rational transfer functions ``num(s) / den(s)``: display, export, the symbolic path and the ``w -> 0`` coefficient."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._lazy import sympy as sp
from ..errors import ParameterError
from .frequency import check_omega, to_db

if TYPE_CHECKING:  # pragma: no cover
    import control


__all__ = ['RationalTransferFunction', 'low_frequency_coefficient', 'COEFFICIENT_RTOL']


#: Leading polynomial coefficients at most this times the largest one are rounding noise (trimmed).
COEFFICIENT_RTOL = 1e-12


def _trim_leading(coefficients: NDArray[np.float64], scale: float) -> NDArray[np.float64]:
    """Drop the leading entries with ``|c| <= COEFFICIENT_RTOL * scale`` (all of them gives ``[0]``)."""
    significant = np.flatnonzero(np.abs(coefficients) > COEFFICIENT_RTOL * scale)
    return coefficients[significant[0]:] if significant.size else np.zeros(1)


def low_frequency_coefficient(taylor: ArrayLike) -> float:
    """``c`` in ``|G(jw)|^2 = g0^2 + c w^2 + O(w^4)`` from the Taylor coefficients ``g0, g1, g2``.

    ``c = g1^2 - 2 g0 g2``. For a unit-DC-gain sub-system, ``log|G(jw)| ~ c w^2 / 2``,
    so the sign of ``c`` decides whether ``|G|`` leaves 1 from above or below.

    Examples
    --------
    >>> low_frequency_coefficient([1.0, -0.5, 0.25])
    -0.25
    """
    g0, g1, g2 = (float(np.real(x)) for x in np.asarray(taylor)[:3])
    return g1 * g1 - 2.0 * g0 * g2


@dataclass(frozen=True, eq=False)
class RationalTransferFunction:
    """``G(s) = num(s) / den(s)``, coefficients highest power first, ``den`` monic.

    Leading coefficients of magnitude at most ``COEFFICIENT_RTOL * max|c|`` (``1e-12`` times
    the largest coefficient of the same polynomial) are dropped, so rounding noise such as a
    ``1e-15 s^3`` term does not raise the degree. Interior and trailing coefficients are kept
    whatever their size (a small constant term is a slow pole or zero, not noise).

    Examples
    --------
    >>> G = RationalTransferFunction([0.9, 0.3], [1.0, 1.5, 0.3])
    >>> G.dc_gain
    1.0
    >>> RationalTransferFunction([-1e-15, 0.8, 1.5], [1.0, 3.2, 4.5, 3.1]).num.tolist()
    [0.8, 1.5]
    """

    num: NDArray[np.float64]
    den: NDArray[np.float64]

    def __post_init__(self) -> None:
        num = np.atleast_1d(np.asarray(self.num, dtype=float))
        den = np.atleast_1d(np.asarray(self.den, dtype=float))
        if num.ndim != 1 or den.ndim != 1 or not np.all(np.isfinite(den)) or not np.all(np.isfinite(num)) \
                or not np.any(den):
            raise ParameterError("transfer function coefficients must be finite 1-D sequences with a non-zero "
                                 f"denominator; got num {num.tolist()}, den {den.tolist()}")
        num = _trim_leading(num, float(np.max(np.abs(num)))) if num.size else np.zeros(1)
        den = _trim_leading(den, float(np.max(np.abs(den))))
        object.__setattr__(self, "num", num / den[0])
        object.__setattr__(self, "den", den / den[0])

    def __call__(self, s: ArrayLike) -> NDArray[np.complex128]:
        """Evaluate at complex ``s``."""
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``G(j w)``."""
        return self(1j * check_omega(omega))

    def magnitude_db(self, omega: ArrayLike) -> NDArray[np.float64]:
        """``20 log10 |G(j w)|``."""
        return to_db(np.abs(self.frequency_response(omega)))

    @property
    def dc_gain(self) -> float:
        """``G(0)``."""
        return float(self.num[-1] / self.den[-1])

    @property
    def poles(self) -> NDArray[np.complex128]:
        """Roots of the denominator."""
        return np.roots(self.den)

    def taylor(self, order: int = 3) -> NDArray[np.float64]:
        """Coefficients ``g0, g1, ...`` of ``G(s) = sum g_k s^k`` around ``s = 0``."""
        num, den = self.num[::-1], self.den[::-1]  # ascending powers
        g = np.zeros(order)
        for k in range(order):
            acc = num[k] if k < num.size else 0.0
            acc -= sum(den[j] * g[k - j] for j in range(1, min(k, den.size - 1) + 1))
            g[k] = acc / den[0]
        return g

    @property
    def low_frequency_coefficient(self) -> float:
        """See :func:`low_frequency_coefficient`."""
        return low_frequency_coefficient(self.taylor())

    def to_control(self) -> control.TransferFunction:
        """python-control ``TransferFunction``."""
        import control

        return control.tf(self.num, self.den)

    def to_sympy(self, s: sp.Symbol | None = None) -> sp.Expr:
        """A sympy rational function in ``s``."""
        s = s if s is not None else sp.Symbol("s")
        return sp.Poly(self.num.tolist(), s).as_expr() / sp.Poly(self.den.tolist(), s).as_expr()
