"""Many drivers of one car-following model at once: their equilibria and linearizations, vectorized.

:class:`VectorLinearizer` lambdifies the symbolic acceleration and its partial derivatives once
with the model's parameters as arguments, then finds every driver's equilibrium gap at a common
v* and its linearization in one pass over numpy arrays (:class:`DriverLinearizations`). The
heterogeneous drivers of :mod:`~symplatoon.models.drivers`, the expected criterion and the
simulator's per-vehicle HDV parameters use it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._lazy import sympy as sp
from .._validation import real
from ..errors import EquilibriumError, ParameterError
from .base import EQUILIBRIUM_GRID, CarFollowingModel, Linearization

__all__ = ["VectorLinearizer", "DriverLinearizations"]

#: Bisection steps polishing each bracketed equilibrium, at most: the bracket shrinks to two adjacent floats
#: (about 45 steps from the grid), after which a step changes nothing and the loop stops.
_BISECTIONS = 80


def _check_names(model: CarFollowingModel, names: Iterable[str]) -> list[str]:
    """The model's parameter names, in its order; raise if ``names`` has another."""
    known = [p.name for p in model.parameters]
    unknown = sorted(set(names) - set(known))
    if unknown:
        raise ParameterError(f"model {model.name} has no parameter {', '.join(unknown)}; expected one of {known}")
    return known


@dataclass(frozen=True)
class DriverLinearizations:
    """Linearizations of many drivers at a common v*, as arrays of one shape.

    Attributes
    ----------
    alpha1, alpha2, alpha3, s_eq : ndarray
        As in :class:`~symplatoon.models.base.Linearization`, one entry per driver.
    v_eq : float

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> VectorLinearizer(ovm()).linearize(15.0, beta=[[0.8, 1.0]]).alpha3.tolist()
    [[0.8, 1.0]]
    """

    alpha1: NDArray[np.float64]
    alpha2: NDArray[np.float64]
    alpha3: NDArray[np.float64]
    s_eq: NDArray[np.float64]
    v_eq: float
    model: str = ""

    def at(self, index: Any) -> Linearization:
        """The :class:`~symplatoon.models.base.Linearization` of one driver (an index into the arrays).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> lins = VectorLinearizer(ovm()).linearize(15.0, alpha=[0.5, 0.6])
        >>> round(lins.at(1).alpha2, 12), round(lins.at(0).s_eq, 12)
        (1.5, 17.0)
        """
        return Linearization(alpha1=float(self.alpha1[index]), alpha2=float(self.alpha2[index]),
                             alpha3=float(self.alpha3[index]), s_eq=float(self.s_eq[index]), v_eq=self.v_eq,
                             model=self.model, equilibrium_method="numeric (vectorized)")


class VectorLinearizer:
    """Equilibria and linearizations of one model for many parameter values at once.

    The acceleration, its partial derivatives, the spacing range and the constraints are
    lambdified once with the parameters as arguments (for a built-in law: its compiled functions,
    the same source shipped in :mod:`symplatoon.models._compiled_laws`); each driver's equilibrium gap is the
    unique sign change of ``f(s, 0, v*)`` on the same 4001-point grid the scalar model searches,
    polished by bisection, so it agrees with
    ``model.with_parameters(...).linearize(v)`` to rounding.

    Parameters
    ----------
    model : CarFollowingModel

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> lins = VectorLinearizer(ovm()).linearize(15.0, alpha=[0.5, 0.7], s_max=[30.0, 40.0])
    >>> lins.s_eq.round(6).tolist(), lins.alpha2.round(6).tolist()
    ([16.0, 21.0], [1.4, 1.6])
    >>> VectorLinearizer(ovm()).linearize(35.0, alpha=[0.5])
    Traceback (most recent call last):
    ...
    symplatoon.errors.EquilibriumError: driver 0 (alpha=0.5) of model OVM has no equilibrium at v = 35 m/s; admissible velocities are 0 < v < 30 m/s
    """

    def __init__(self, model: CarFollowingModel) -> None:
        if not isinstance(model, CarFollowingModel):
            raise ParameterError(f"model must be a CarFollowingModel; got {type(model).__name__}")
        self.model = model
        self.names = tuple(p.name for p in model.parameters)

    @cached_property
    def _functions(self) -> dict[str, Any]:
        law = self.model._law
        if law is not None:  # a built-in law: its compiled functions (the same lambdify source, shipped)
            compiled = law.compiled
            return {"f": compiled.acceleration, "partials": compiled.partials, "spacing": compiled.spacing,
                    "velocity": compiled.velocity, "constraints": list(compiled.constraints)}
        from .base import DS, S, V

        symbols = [self.model.symbols[name] for name in self.names]
        arguments = (S, DS, V, *symbols)
        f_s, f_ds, f_v = self.model.partial_derivatives()
        constraints = [sp.lambdify(symbols, c, modules="numpy") for c in self.model.constraints]
        return {"f": sp.lambdify(arguments, self.model.acceleration, modules="numpy"),
                "partials": sp.lambdify(arguments, [f_s, f_ds, f_v], modules="numpy"),
                "spacing": sp.lambdify(symbols, list(self.model.spacing_range), modules="numpy"),
                "velocity": sp.lambdify(symbols, list(self.model.velocity_range), modules="numpy"),
                "constraints": constraints}

    @property
    def acceleration(self) -> Any:
        """``f(s, ds, v, *theta)`` for numpy, ``theta`` the parameters in ``names`` order (arrays broadcast).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> f = VectorLinearizer(ovm()).acceleration
        >>> abs(float(f(17.0, 0.0, 15.0, *ovm().values.values()))) < 1e-12  # the equilibrium s* = 17 m
        True
        """
        return self._functions["f"]

    def parameter_arrays(self, values: Mapping[str, ArrayLike]) -> tuple[dict[str, NDArray[np.float64]], tuple[int, ...]]:
        """Every parameter as an array of the common broadcast shape (the model's value where not given)."""
        _check_names(self.model, values)
        arrays = {name: np.asarray(value, dtype=float) for name, value in values.items()}
        bad = [name for name, a in arrays.items() if not np.all(np.isfinite(a))]
        if bad:
            raise ParameterError(f"parameter {bad[0]} must be finite for every driver; got {arrays[bad[0]]}")
        try:
            shape = np.broadcast_shapes(*(a.shape for a in arrays.values())) if arrays else ()
        except ValueError:
            raise ParameterError("parameter arrays must have one common shape; got "
                                 f"{ {n: a.shape for n, a in arrays.items()} }") from None
        nominal = self.model.values
        return {name: np.broadcast_to(arrays.get(name, nominal[name]), shape).astype(float)
                for name in self.names}, shape

    def _driver(self, arrays: Mapping[str, NDArray[np.float64]], given: Sequence[str], index: int) -> str:
        shown = ", ".join(f"{n}={arrays[n][index]:g}" for n in given) or "nominal"
        return f"driver {index} ({shown}) of model {self.model.name}"

    def linearize(self, v: float, **values: ArrayLike) -> DriverLinearizations:
        """Linearizations at v* of the drivers whose parameters are ``values`` (arrays broadcast together).

        Raises
        ------
        ParameterError
            A parameter outside its admissible range or a violated constraint, naming the driver.
        EquilibriumError
            A driver without a unique equilibrium at ``v`` (or not differentiable there), named.
        """
        v = real("equilibrium velocity v", v)
        arrays, shape = self.parameter_arrays(values)
        given = [n for n in self.names if n in values]
        flat = {n: a.ravel() for n, a in arrays.items()}
        count = int(np.prod(shape, dtype=int))
        theta = [flat[n] for n in self.names]
        self._check_ranges(flat, given)
        functions = self._functions
        with np.errstate(all="ignore"):
            for rule in functions["constraints"]:
                ok = np.broadcast_to(np.asarray(rule(*theta), dtype=bool), (count,))
                if not ok.all():
                    i = int(np.argmin(ok))
                    raise ParameterError(f"{self._driver(flat, given, i)} violates the constraint "
                                         f"{self.model.constraints[functions['constraints'].index(rule)]}")
            v_low, v_high = (np.broadcast_to(np.asarray(b, dtype=float), (count,))
                             for b in functions["velocity"](*theta))
        outside = ~((v_low < v) & (v < v_high))
        if outside.any():
            i = int(np.argmax(outside))
            raise EquilibriumError(f"{self._driver(flat, given, i)} has no equilibrium at v = {v:g} m/s; "
                                   f"admissible velocities are {v_low[i]:g} < v < {v_high[i]:g} m/s")
        s_eq = self._equilibria(v, theta, count, flat, given)
        with np.errstate(all="ignore"):
            f_s, f_ds, f_v = (np.broadcast_to(np.asarray(d, dtype=float), (count,))
                              for d in functions["partials"](s_eq, 0.0, v, *theta))
        finite = np.isfinite(f_s) & np.isfinite(f_ds) & np.isfinite(f_v)
        if not finite.all():
            i = int(np.argmin(finite))
            raise EquilibriumError(f"{self._driver(flat, given, i)} is not differentiable at its equilibrium "
                                   f"s = {s_eq[i]:g} m, v = {v:g} m/s")
        return DriverLinearizations(alpha1=f_s.reshape(shape), alpha2=(f_ds - f_v).reshape(shape),
                                    alpha3=f_ds.reshape(shape).copy(), s_eq=s_eq.reshape(shape), v_eq=v,
                                    model=self.model.name)

    def _check_ranges(self, flat: Mapping[str, NDArray[np.float64]], given: Sequence[str]) -> None:
        for parameter in self.model.parameters:
            if parameter.name not in given:
                continue
            a = flat[parameter.name]
            bad = np.zeros(a.shape, dtype=bool)
            if parameter.lower is not None:
                bad |= (a <= parameter.lower) if parameter.lower_open else (a < parameter.lower)
            if parameter.upper is not None:
                bad |= a > parameter.upper
            if bad.any():
                i = int(np.argmax(bad))
                low = "" if parameter.lower is None else f"{'>' if parameter.lower_open else '>='} {parameter.lower:g}"
                high = "" if parameter.upper is None else f"<= {parameter.upper:g}"
                raise ParameterError(f"{self._driver(flat, given, i)}: parameter {parameter.name} must be "
                                     f"{' and '.join(x for x in (low, high) if x)}; got {a[i]:g}")

    def _equilibria(self, v: float, theta: list[NDArray[np.float64]], count: int,
                    flat: Mapping[str, NDArray[np.float64]], given: Sequence[str]) -> NDArray[np.float64]:
        f = self._functions["f"]
        with np.errstate(all="ignore"):
            low, high = (np.broadcast_to(np.asarray(b, dtype=float), (count,)).copy()
                         for b in self._functions["spacing"](*theta))
        upper = np.where(np.isfinite(high), high, low + 10.0)
        s_eq = np.full(count, np.nan)
        pending = np.arange(count)
        while pending.size:
            lo, hi = low[pending], upper[pending]
            grid = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, EQUILIBRIUM_GRID)[None, 1:-1]
            args = [t[pending, None] for t in theta]
            with np.errstate(all="ignore"):
                values = np.broadcast_to(np.asarray(f(grid, 0.0, v, *args), dtype=float), grid.shape)
            finite = np.isfinite(values)
            sign = np.sign(values)
            crossing = (sign[:, :-1] * sign[:, 1:] < 0) & finite[:, :-1] & finite[:, 1:]
            exact = (values == 0.0) & finite
            roots = crossing.sum(axis=1) + exact.sum(axis=1)
            expand = (roots == 0) & ~np.isfinite(high[pending]) & (hi - lo < 1e6)
            wrong = (roots != 1) & ~expand
            if wrong.any():
                j = int(np.argmax(wrong))
                i = int(pending[j])
                what = "no root" if roots[j] == 0 else f"{int(roots[j])} roots"
                raise EquilibriumError(f"{self._driver(flat, given, i)} has no unique equilibrium at v = {v:g} m/s: "
                                       f"f(s, 0, v) = 0 has {what} for {low[i]:g} < s < {high[i]:g} m")
            done = ~expand
            rows = np.flatnonzero(done)
            has_exact = exact[rows].any(axis=1)
            column = np.where(has_exact, np.argmax(exact[rows], axis=1), np.argmax(crossing[rows], axis=1))
            a = grid[rows, column]
            b = np.where(has_exact, a, grid[rows, np.minimum(column + 1, grid.shape[1] - 1)])
            fa = values[rows, column]
            rows_theta = [t[pending[rows]] for t in theta]
            for _ in range(_BISECTIONS):
                mid = 0.5 * (a + b)
                if np.all((mid == a) | (mid == b)):  # every bracket is two adjacent floats: a fixed point from here
                    break
                with np.errstate(all="ignore"):
                    fm = np.broadcast_to(np.asarray(f(mid, 0.0, v, *rows_theta), dtype=float), mid.shape)
                left = np.sign(fm) == np.sign(fa)
                a, fa = np.where(left, mid, a), np.where(left, fm, fa)
                b = np.where(left, b, mid)
            s_eq[pending[rows]] = np.where(has_exact, a, 0.5 * (a + b))
            pending = pending[expand]
            upper[pending] = low[pending] + 4.0 * (upper[pending] - low[pending])
        return s_eq
