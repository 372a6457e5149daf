"""A car-following law evaluated over one row of vehicles at once, for the numba loop.

Imported only by the numba backend (:mod:`symplatoon.simulation._numba`).

:func:`row_law` turns a model's sympy expression into a C callback
``law(s, ds, v, theta, out, n)`` over ``n`` contiguous doubles, compiled so that the loop over
the vehicles vectorizes (4 lanes on AVX2): every ``Piecewise`` branch is computed and one
selected, and ``cos``/``sin`` are the kernels below instead of libm's. Why the kernels:
on the 2-core machine this project is measured on, glibc's ``cos`` costs 12 ns per call
in a hot loop (about 25 ns inside the simulator), the OVM law needs one per human-driven
vehicle and step, and it was two thirds of the simulator's time; numba's pip build has no
vector math library (``numba -s``: "SVML Operational: False"), so no library routine is
faster. The kernel costs ~5 ns per element here, vectorized.

Kernel: Cody-Waite reduction ``r = x - k pi/2`` (``k = round(2x / pi)``) with pi/2 split in
three parts, the first two 33 bits long so that ``k * part`` is exact for ``|k| < 2^20``, then
the Taylor polynomials of ``cos r`` (degree 18) and ``sin r`` (degree 19) on
``|r| <= pi/4``, whose truncation errors (< 1e-20) are far below an ulp; the coefficients
are ``(-1)^j / n!`` rounded once. The result is within one ulp of the exact value (checked
against mpmath in ``tests/simulation/test_row_law.py``), as libm's is, but the two differ in the last bit
for ~15 % of arguments: the numba backend agrees with the numpy engine to rounding, not bit
for bit.

Arguments the kernel does not cover (``|x| >= 2^20``, inf, NaN) are caught by a check
evaluated in the same loop (the sum of ``|argument|`` over the expression's ``cos``/``sin``
calls, and ``sec``/``csc``/``sinc``, which print as them; NaN-propagating); when any element of the row fails it, the whole row is evaluated
again by the model's :meth:`~symplatoon.models.CarFollowingModel.compiled_acceleration`
(libm, branches taken lazily), so such inputs get libm's values.

**Per-vehicle parameters.** ``row_law(model, parameters)`` keeps the named model parameters
as arguments: vehicle ``i`` reads parameter ``p`` (``p``-th of ``parameters``) at
``theta[p n + i]``, the others are the model's values. Without parameters ``theta`` is not
read, and the law is the one of the model's numeric expression.
"""

from __future__ import annotations

import math
from functools import lru_cache
from collections.abc import Sequence
from typing import Any

import mpmath
import numba
import sympy as sp
from numba import types
from sympy.printing.pycode import PythonCodePrinter

from ..errors import ModelError
from ..models import DS, S, V, CarFollowingModel

__all__ = ["ROW_LAW_SIGNATURE", "TRIG_LIMIT", "kernel_cos", "kernel_sin", "row_law"]

_DOUBLES = types.CPointer(types.float64)
#: ``void law(const double *s, const double *ds, const double *v, const double *theta, double *out, int64 n)``.
ROW_LAW_SIGNATURE = types.void(_DOUBLES, _DOUBLES, _DOUBLES, _DOUBLES, _DOUBLES, types.int64)
#: The kernels' range: within 1.5 ulp (1.06 measured) for ``|x| < TRIG_LIMIT`` (``|k| < 2^20``).
TRIG_LIMIT = 2.0**20


def _pi_over_two_parts() -> tuple[float, float, float]:
    """pi/2 = p1 + p2 + p3 to ~2^-125, p1 and p2 with 33 significant bits."""
    with mpmath.workprec(256):
        rest = mpmath.pi / 2
        parts = []
        for _ in range(2):
            mantissa, exponent = mpmath.frexp(rest)
            part = mpmath.ldexp(mpmath.floor(mpmath.ldexp(mantissa, 33)), exponent - 33)
            parts.append(float(part))
            rest -= part
        return parts[0], parts[1], float(rest)


_P1, _P2, _P3 = _pi_over_two_parts()
_TWO_OVER_PI = 2 / math.pi
_C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9 = ((-1) ** j / math.factorial(2 * j) for j in range(2, 10))
_S1, _S2, _S3, _S4, _S5, _S6, _S7, _S8, _S9 = ((-1) ** j / math.factorial(2 * j + 1) for j in range(1, 10))


@numba.njit(error_model="numpy", inline="always", cache=True)
def _shifted_cos(x: float, shift: float) -> float:
    """``cos(x - shift pi/2)`` for ``|x| < TRIG_LIMIT``, without branches (``shift`` 0 or 1)."""
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    # x - k pi/2 as r + c (double-double): x - k P1 and k P2 are exact, TwoSum keeps the rounding
    # error of their difference, k P3 (~1e-16 |k|) enters the tail
    t = x - k * _P1
    w = k * _P2
    r = t - w
    back = r - t
    c = ((t - (r - back)) - (w + back)) - k * _P3
    head = r + c if c != 0.0 else r  # keeps the sign of r = -0.0
    c = c - (head - r)
    r = head
    z = r * r
    # sin(r + c) = sin r + c cos r, cos(r + c) = cos r - c sin r, to first order in c (|c| < 1e-15)
    correction = (r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * (_S6 + z * (_S7 + z * (_S8 + z * _S9))))))))
                  + c * (1.0 - 0.5 * z))
    sin_r = r + correction if correction != 0.0 else r  # keeps the sign of r = -0.0
    half = 0.5 * z  # cos r = (1 - z/2) + z^2 (1/4! - ...), with the rounding error of 1 - z/2 added back
    one_minus_half = 1.0 - half
    tail = z * z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * (_C6 + z * (_C7 + z * (_C8 + z * _C9)))))))
    cos_r = one_minus_half + (((1.0 - one_minus_half) - half) + (tail - c * r))
    q = k - shift
    q = q - 4.0 * math.floor(q * 0.25)  # quadrant 0..3 (NaN for NaN x: both selections give NaN)
    p = sin_r if (q == 1.0 or q == 3.0) else cos_r
    return -p if (q == 1.0 or q == 2.0) else p  # cos(r + q pi/2) = cos r, -sin r, -cos r, sin r


@numba.njit(error_model="numpy", inline="always", cache=True)
def kernel_cos(x: float) -> float:
    """``cos(x)`` within one ulp for ``|x| < TRIG_LIMIT`` (no check: see the module docstring)."""
    return _shifted_cos(x, 0.0)


@numba.njit(error_model="numpy", inline="always", cache=True)
def kernel_sin(x: float) -> float:
    """``sin(x) = cos(x - pi/2)`` within one ulp for ``|x| < TRIG_LIMIT`` (no check)."""
    return _shifted_cos(x, 1.0)


@numba.njit(error_model="numpy", inline="always", cache=True)
def _select(condition: bool, value: float, otherwise: float) -> float:
    return value if condition else otherwise


class _BranchFreePrinter(PythonCodePrinter):
    """Python code in which ``Piecewise`` evaluates every branch and selects one."""

    def _print_Piecewise(self, expr: sp.Piecewise) -> str:
        *pieces, last = expr.args
        code = self._print(last.expr) if last.cond == sp.true else "_nan"
        for piece in reversed(pieces):
            code = f"_select({self._print(piece.cond)}, {self._print(piece.expr)}, {code})"
        return code


_NAMESPACE = {"cos": kernel_cos, "sin": kernel_sin, "_select": _select, "_nan": math.nan}
#: sympy functions the printer writes with ``cos``/``sin`` (sec -> 1/cos, csc -> 1/sin, sinc -> sin(x)/x).
_PRINTED_WITH_COS_OR_SIN = (sp.cos, sp.sin, sp.sec, sp.csc, sp.sinc)


def _inlined(expr: sp.Expr, parameters: tuple[sp.Symbol, ...]) -> Any:
    """``expr`` as a numba function ``point(s, ds, v, theta, i, n)`` inlined into its callers (numba IR
    level), parameter ``p`` read at ``theta[p n + i]``."""
    printer = _BranchFreePrinter({"fully_qualified_modules": False, "inline": True, "allow_unknown_functions": True,
                                  "user_functions": {name: name for name in _NAMESPACE}})
    function = sp.lambdify((S, DS, V, *parameters), expr, modules=[_NAMESPACE, "math"], printer=printer)
    return _reading_parameters(numba.njit(error_model="numpy", inline="always")(function), len(parameters))


def _reading_parameters(function: Any, count: int) -> Any:
    """``point(s, ds, v, theta, i, n) = function(s, ds, v, theta[i], theta[n + i], ...)`` (``count`` parameters)."""
    arguments = "".join(f", theta[{p} * n + i]" for p in range(count))
    namespace = {"function": function}
    exec(f"def point(s, ds, v, theta, i, n):\n    return function(s, ds, v{arguments})\n", namespace)  # noqa: S102
    return numba.njit(error_model="numpy", inline="always")(namespace["point"])


@lru_cache(maxsize=64)
def _row_law(name: str, expr: sp.Expr, exact: Any, parameters: tuple[sp.Symbol, ...]) -> Any:
    calls = expr.atoms(*_PRINTED_WITH_COS_OR_SIN)
    trig_arguments = sorted((call.args[0] for call in calls), key=sp.default_sort_key)
    try:
        fast = _inlined(expr, parameters)
        reach = _inlined(sp.Add(*(sp.Abs(argument) for argument in trig_arguments)), parameters)  # NaN stays NaN
        if parameters:  # libm's law with the parameters as arguments
            exact = numba.njit(error_model="numpy")(sp.lambdify((S, DS, V, *parameters), expr, modules="math"))
        return numba.cfunc(ROW_LAW_SIGNATURE, error_model="numpy")(
            _law_over_rows(fast, reach, _reading_parameters(exact, len(parameters)), len(parameters)))
    except Exception as exc:  # noqa: BLE001 - sympy printers and numba typing raise many kinds
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"model {name}: numba cannot compile the acceleration {expr} for rows ({reason})") from exc


def _law_over_rows(fast: Any, reach: Any, exact: Any, count: int) -> Any:
    """The function compiled as the row callback, around the inlined law ``fast`` and range check ``reach``."""

    def law(s_pointer, ds_pointer, v_pointer, theta_pointer, out_pointer, n):  # type: ignore[no-untyped-def]
        s, ds = numba.carray(s_pointer, n), numba.carray(ds_pointer, n)
        v, out = numba.carray(v_pointer, n), numba.carray(out_pointer, n)
        theta = numba.carray(theta_pointer, count * n)  # read by the parameterized laws only
        outside = 0
        for i in range(n):
            out[i] = fast(s[i], ds[i], v[i], theta, i, n)
            outside += 0 if reach(s[i], ds[i], v[i], theta, i, n) < TRIG_LIMIT else 1
        if outside:
            for i in range(n):
                out[i] = exact(s[i], ds[i], v[i], theta, i, n)

    return law


def row_law(model: CarFollowingModel, parameters: Sequence[str] = ()) -> Any:
    """The C callback ``law(s, ds, v, theta, out, n)`` of ``model`` (memoized per expression).

    ``out[i]`` is the model's acceleration at ``(s[i], ds[i], v[i])``, within an ulp or two of
    :meth:`~symplatoon.models.CarFollowingModel.compiled_acceleration` (exactly it when any
    element's ``cos``/``sin`` argument leaves the kernels' range). With ``parameters`` (names
    of model parameters) vehicle ``i`` has its own values of them, ``theta[p n + i]``; the
    other parameters keep the model's values.

    Raises
    ------
    ModelError
        numba cannot compile the model's expression.

    Examples
    --------
    >>> import ctypes
    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.simulation._row_law import row_law
    >>> law = row_law(ovm())
    >>> s, ds, v, out = np.array([10.0, 17.0, 40.0]), np.zeros(3), np.full(3, 15.0), np.empty(3)
    >>> pointers = lambda *arrays: [a.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for a in arrays]
    >>> law.ctypes(*pointers(s, ds, v, np.empty(1), out), 3)
    >>> exact = ovm().compiled_acceleration()
    >>> bool(np.allclose(out, [exact(*point) for point in zip(s, ds, v)], rtol=1e-15, atol=1e-15))
    True

    Three drivers with their own ``alpha`` (theta holds one row per parameter):

    >>> alpha = np.array([0.5, 0.6, 0.7])
    >>> row_law(ovm(), ["alpha"]).ctypes(*pointers(s, ds, v, alpha, out), 3)
    >>> bool(np.allclose(out, [ovm(alpha=a).compiled_acceleration()(*p) for a, p in zip(alpha, zip(s, ds, v))],
    ...                  rtol=1e-14, atol=1e-14))
    True
    """
    names = tuple(parameters)
    known = model.symbols
    unknown = sorted(set(names) - set(known))
    if unknown:
        raise ModelError(f"model {model.name} has no parameter {', '.join(unknown)}; expected one of {sorted(known)}")
    if not names:
        return _row_law(model.name, model.numeric_acceleration, model.compiled_acceleration(), ())
    symbols = tuple(known[name] for name in names)
    fixed = {symbol: value for symbol, value in model.symbol_values.items() if symbol not in symbols}
    return _row_law(model.name, model.acceleration.subs(fixed), None, symbols)
