"""Scalar validators shared by the whole package (one place for the error wording)."""

from __future__ import annotations

import math
from numbers import Integral, Real

from .errors import ParameterError


def real(name: str, value: object, *, low: float | None = None, high: float | None = None,
         low_open: bool = False, high_open: bool = False) -> float:
    """Return ``value`` as a finite float inside the given bounds, or raise :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(f"{name} must be a real number; got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ParameterError(f"{name} must be finite; got {number!r}")
    if low is not None and (number < low or (low_open and number == low)):
        relation = ">" if low_open else ">="
        raise ParameterError(f"{name} must be {relation} {low:g}; got {number:g}")
    if high is not None and (number > high or (high_open and number == high)):
        relation = "<" if high_open else "<="
        raise ParameterError(f"{name} must be {relation} {high:g}; got {number:g}")
    return number


def integer(name: str, value: object, *, low: int | None = None) -> int:
    """Return ``value`` as an int no smaller than ``low``, or raise :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ParameterError(f"{name} must be an integer; got {value!r}")
    number = int(value)
    if low is not None and number < low:
        raise ParameterError(f"{name} must be >= {low}; got {number}")
    return number


def penetration(value: object, name: str = "penetration rate p") -> float:
    """A CAV penetration rate in [0, 1]."""
    return real(name, value, low=0.0, high=1.0)
