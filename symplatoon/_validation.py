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


#: Largest maximum platoon size M that the analysis and the simulator accept. Every platoon
#: ``m = 2..M`` is designed and its ``2m``-state closed loop evaluated, a cost growing about as
#: ``M^4``. Measured ``symplatoon critical --topology MSL --mps M`` on a shared, loaded 2-core
#: machine: M = 10, 20, 40, 50 took 1.8, 2.7, 11, 22 s of CPU (5.6, 6.1, 20, 53 s wall), of which
#: about 1.5 s is start-up; ``simulate --mps`` took 24 s wall for M = 50 and 99 s for M = 100.
#: Larger M is not negligible physically (the critical rate keeps falling, 0.024 at M = 50), it
#: is only too slow to compute here.
MAX_MPS = 50

_MAX_MPS_REASON = "every platoon 2..M is designed and evaluated, a cost growing about as M^4: M = 50 takes 20-50 s"


def integer(name: str, value: object, *, low: int | None = None, high: int | None = None, why: str = "") -> int:
    """Return ``value`` as an int in ``[low, high]``, or raise :class:`ParameterError` (``why`` explains ``high``).

    Examples
    --------
    >>> integer("seeds", 3, low=1)
    3
    >>> integer("seeds", 30, high=20, why="enough")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: seeds must be <= 20; got 30 (enough)
    """
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ParameterError(f"{name} must be an integer; got {value!r}")
    number = int(value)
    if low is not None and number < low:
        raise ParameterError(f"{name} must be >= {low}; got {number}")
    if high is not None and number > high:
        raise ParameterError(f"{name} must be <= {high}; got {number}" + (f" ({why})" if why else ""))
    return number


def max_platoon_size(value: object, name: str = "maximum platoon size M") -> int:
    """A maximum platoon size M in ``[2, MAX_MPS]``; the error above the bound says why it exists.

    Examples
    --------
    >>> max_platoon_size(8)
    8
    >>> max_platoon_size(500, "--mps")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --mps must be <= 50; got 500 (every platoon 2..M is designed and evaluated, a cost growing about as M^4: M = 50 takes 20-50 s)
    """
    return integer(name, value, low=2, high=MAX_MPS, why=_MAX_MPS_REASON)


#: The paper reads critical rates on this grid (10 % steps, 0 and 100 % included).
PAPER_GRID: tuple[float, ...] = tuple(round(0.1 * k, 10) for k in range(11))
#: Its interior, 10 % to 90 %: the rates of Fig. 2's curves, Fig. 4 and the default sweep.
PENETRATIONS: tuple[float, ...] = PAPER_GRID[1:-1]


def json_number(value: object) -> float | None:
    """``value`` as a float for JSON, or None where it is NaN or infinite (JSON has neither).

    Examples
    --------
    >>> json_number(1), json_number(float("nan")), json_number(None)
    (1.0, None, None)
    """
    if value is None:
        return None
    number = float(value)  # type: ignore[arg-type]
    return number if math.isfinite(number) else None


def penetration(value: object, name: str = "penetration rate p") -> float:
    """A CAV penetration rate in [0, 1]."""
    return real(name, value, low=0.0, high=1.0)
