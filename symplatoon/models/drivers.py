"""Heterogeneous human drivers: distributions of car-following parameters and their linearizations.

A :class:`DriverPopulation` attaches a distribution to some parameters of an HDV model (the
others keep the model's values): :class:`Fixed` per-vehicle lists (the DeeP-LCC eight-vehicle
set), :class:`Uniform` boxes (soc-ucsd/mixed-traffic) and :class:`Normal` laws, optionally
truncated. It gives

- seeded per-vehicle draws (:meth:`DriverPopulation.draw`), shaped ``(N,)`` or ``(B, N)`` for
  the simulator's ``hdv_parameters``;
- the quadrature nodes of one driver (:meth:`DriverPopulation.driver_nodes`) and Monte Carlo
  samples of drivers (:meth:`DriverPopulation.sample_drivers`), used by the expected criterion
  of :mod:`symplatoon.criterion.expectation`;
- every driver's equilibrium and linearization at the common v*, vectorised over drivers
  (:class:`VectorLinearizer`: the symbolic acceleration and its partial derivatives are
  lambdified once with the parameters as arguments).

**Fixed lists are cycled**: vehicle ``i`` (1-based) gets entry ``(i - 1) mod L``; every Fixed
list of a population has the same length ``L``, and the lists are joint (vehicle ``i`` takes
the ``i``-th entry of each), so in the criterion they form an empirical distribution of ``L``
equally likely drivers. Random parameters are independent of each other and of the lists.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Union

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import EquilibriumError, ParameterError
from .base import DS, EQUILIBRIUM_GRID, S, V, CarFollowingModel, Linearization

__all__ = ["Fixed", "Uniform", "Normal", "Distribution", "DriverPopulation", "VectorLinearizer",
           "DriverLinearizations", "GAINS"]

#: Bisection steps polishing each bracketed equilibrium (the bracket shrinks to rounding).
_BISECTIONS = 80
#: How the platoon gains meet the drivers (:class:`DriverPopulation` ``gains``).
GAINS = ("nominal", "per-realisation")


def _check_names(model: CarFollowingModel, names: Iterable[str]) -> list[str]:
    """The model's parameter names, in its order; raise if ``names`` has another."""
    known = [p.name for p in model.parameters]
    unknown = sorted(set(names) - set(known))
    if unknown:
        raise ParameterError(f"model {model.name} has no parameter {', '.join(unknown)}; expected one of {known}")
    return known


def _float_tuple(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
        raise ParameterError(f"{name} must be a non-empty sequence of numbers; got {values!r}")
    return tuple(real(f"{name}[{i}]", v) for i, v in enumerate(values))


@dataclass(frozen=True)
class Fixed:
    """One value per vehicle, cycled over the string (vehicle ``i`` takes ``values[(i - 1) % L]``).

    Examples
    --------
    >>> Fixed((0.45, 0.75)).cycle(5).tolist(), Fixed((0.6,)).zero_width
    ([0.45, 0.75, 0.45, 0.75, 0.45], True)
    """

    values: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", _float_tuple("Fixed values", self.values))

    @property
    def zero_width(self) -> bool:
        """Whether every value is the same."""
        return min(self.values) == max(self.values)

    def cycle(self, n: int) -> NDArray[np.float64]:
        """The values of vehicles 1..n."""
        return np.resize(np.asarray(self.values, dtype=float), n)


@dataclass(frozen=True)
class Uniform:
    """``U[low, high]``; Gauss-Legendre nodes in the criterion.

    Examples
    --------
    >>> values, weights = Uniform(0.5, 0.7).nodes(3)
    >>> values.round(4).tolist(), round(float(weights.sum()), 12)
    ([0.5225, 0.6, 0.6775], 1.0)
    >>> Uniform(0.7, 0.5)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: Uniform high must be >= 0.7; got 0.5
    """

    low: float
    high: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "low", real("Uniform low", self.low))
        object.__setattr__(self, "high", real("Uniform high", self.high, low=self.low))

    @property
    def zero_width(self) -> bool:
        """Whether ``low == high``."""
        return self.low == self.high

    @property
    def centre(self) -> float:
        """The value of a zero-width box."""
        return self.low

    def nodes(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``n`` Gauss-Legendre nodes on ``[low, high]`` and weights summing to 1."""
        x, w = np.polynomial.legendre.leggauss(n)
        return self.low + (self.high - self.low) * (x + 1.0) / 2.0, w / 2.0

    def sample(self, rng: np.random.Generator, size: Any) -> NDArray[np.float64]:
        """Independent draws."""
        return rng.uniform(self.low, self.high, size)


@dataclass(frozen=True)
class Normal:
    """``N(mean, std^2)``, optionally truncated to ``[low, high]``.

    Untruncated: Gauss-Hermite nodes in the criterion. Truncated: Gauss-Legendre nodes in the
    probability ``u`` mapped through the truncated quantile function.

    Examples
    --------
    >>> values, weights = Normal(0.6, 0.05).nodes(3)
    >>> values.round(4).tolist(), weights.round(4).tolist()
    ([0.5134, 0.6, 0.6866], [0.1667, 0.6667, 0.1667])
    >>> bool(Normal(0.6, 0.05, low=0.55).nodes(3)[0].min() > 0.55)
    True
    """

    mean: float
    std: float
    low: float = -math.inf
    high: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", real("Normal mean", self.mean))
        object.__setattr__(self, "std", real("Normal std", self.std, low=0.0))
        low = float(self.low)
        if math.isnan(low) or low >= self.mean and self.std > 0:
            raise ParameterError(f"Normal low must be < mean {self.mean:g}; got {self.low!r}")
        object.__setattr__(self, "low", low)
        high = float(self.high)
        if math.isnan(high) or high <= self.mean and self.std > 0:
            raise ParameterError(f"Normal high must be > mean {self.mean:g}; got {self.high!r}")
        object.__setattr__(self, "high", high)

    @property
    def zero_width(self) -> bool:
        """Whether ``std == 0``."""
        return self.std == 0.0

    @property
    def centre(self) -> float:
        """The value of a zero-width law."""
        return self.mean

    @property
    def truncated(self) -> bool:
        """Whether a bound is finite."""
        return math.isfinite(self.low) or math.isfinite(self.high)

    def _standard_bounds(self) -> tuple[float, float]:
        return (self.low - self.mean) / self.std, (self.high - self.mean) / self.std

    def nodes(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``n`` nodes and weights summing to 1 (see class docs)."""
        if self.std == 0.0:
            return np.full(n, self.mean), np.full(n, 1.0 / n)
        if not self.truncated:
            x, w = np.polynomial.hermite_e.hermegauss(n)
            return self.mean + self.std * x, w / w.sum()
        from scipy.stats import truncnorm

        u, w = np.polynomial.legendre.leggauss(n)
        a, b = self._standard_bounds()
        return truncnorm.ppf((u + 1.0) / 2.0, a, b, loc=self.mean, scale=self.std), w / 2.0

    def sample(self, rng: np.random.Generator, size: Any) -> NDArray[np.float64]:
        """Independent draws (rejection-free: through the truncated quantile function)."""
        if self.std == 0.0 or not self.truncated:
            return self.mean + self.std * rng.standard_normal(size)
        from scipy.stats import truncnorm

        a, b = self._standard_bounds()
        return truncnorm.ppf(rng.uniform(0.0, 1.0, size), a, b, loc=self.mean, scale=self.std)


Distribution = Union[Fixed, Uniform, Normal]
_DISTRIBUTIONS = (Fixed, Uniform, Normal)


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
                             model=self.model, equilibrium_method="numeric (vectorised)")


class VectorLinearizer:
    """Equilibria and linearizations of one model for many parameter values at once.

    The acceleration, its partial derivatives, the spacing range and the constraints are
    lambdified once with the parameters as arguments; each driver's equilibrium gap is the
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
        """``f(s, ds, v, *theta)`` for numpy, ``theta`` the parameters in :attr:`names` order (arrays broadcast).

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
                with np.errstate(all="ignore"):
                    fm = np.broadcast_to(np.asarray(f(mid, 0.0, v, *rows_theta), dtype=float), mid.shape)
                left = np.sign(fm) == np.sign(fa)
                a, fa = np.where(left, mid, a), np.where(left, fm, fa)
                b = np.where(left, b, mid)
            s_eq[pending[rows]] = np.where(has_exact, a, 0.5 * (a + b))
            pending = pending[expand]
            upper[pending] = low[pending] + 4.0 * (upper[pending] - low[pending])
        return s_eq


def _distribution(name: str, value: Any) -> Distribution:
    if isinstance(value, _DISTRIBUTIONS):
        return value
    raise ParameterError(f"distribution of {name} must be Fixed, Uniform or Normal; got {value!r}")


@dataclass(frozen=True, eq=False)
class DriverPopulation:
    """HDV drivers whose parameters follow distributions around a nominal model.

    Parameters
    ----------
    model : CarFollowingModel
        The nominal HDV model (the design model of the platoon gains); parameters without a
        distribution keep its values.
    distributions : mapping
        Parameter name -> :class:`Fixed`, :class:`Uniform` or :class:`Normal`.
    seed : int
        Seed of the Monte Carlo samples of the criterion (draws take their own seed).
    samples : int
        Monte Carlo samples per sub-system kind when quadrature is too large.
    nodes : int
        Quadrature nodes per continuous parameter of one driver.
    max_nodes : int
        Largest tensor quadrature (nodes per driver to the power of the HDVs of a sub-system);
        past it the sub-system is sampled.
    gains : {"nominal", "per-realisation"}
        ``"nominal"``: every platoon's gain is designed once, on the nominal model.
        ``"per-realisation"``: each node or sample of a platoon (and each platoon of a realisation
        with per-vehicle parameters) gets its own design on the plant of its drivers.

    Examples
    --------
    The soc-ucsd/mixed-traffic box, and the DeeP-LCC set (``s_go`` is the OVM's ``s_max``):

    >>> from symplatoon.models import ovm
    >>> box = DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0),
    ...                                "s_max": Uniform(30.0, 40.0)})
    >>> draws = box.draw(8, seed=1, n_runs=2)
    >>> sorted(draws), draws["alpha"].shape, bool(((draws["alpha"] >= 0.5) & (draws["alpha"] <= 0.7)).all())
    (['alpha', 'beta', 's_max'], (2, 8), True)
    >>> deep = DriverPopulation(ovm(), {"alpha": Fixed((0.45, 0.75, 0.60, 0.70, 0.50, 0.60, 0.40, 0.80))})
    >>> deep.draw(10)["alpha"].tolist()[7:]
    [0.8, 0.45, 0.75]
    >>> box.zero_width, DriverPopulation(ovm(), {"alpha": Uniform(0.6, 0.6)}).nominal
    (False, True)
    >>> DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7)}, gains="own")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: gains must be one of ['nominal', 'per-realisation']; got 'own'
    """

    model: CarFollowingModel
    distributions: Mapping[str, Distribution] = field(default_factory=dict)
    seed: int = 0
    samples: int = 256
    nodes: int = 3
    max_nodes: int = 729
    gains: str = "nominal"

    def __post_init__(self) -> None:
        if not isinstance(self.model, CarFollowingModel):
            raise ParameterError(f"model must be a CarFollowingModel; got {type(self.model).__name__}")
        if not isinstance(self.distributions, Mapping):
            raise ParameterError(f"distributions must be a mapping name -> distribution; got {self.distributions!r}")
        known = _check_names(self.model, self.distributions)
        table = {name: _distribution(name, self.distributions[name]) for name in known if name in self.distributions}
        object.__setattr__(self, "distributions", table)
        lengths = {len(d.values) for d in table.values() if isinstance(d, Fixed)}
        if len(lengths) > 1:
            raise ParameterError(f"Fixed lists must all have the same length (one entry per vehicle); got {sorted(lengths)}")
        object.__setattr__(self, "seed", integer("seed", self.seed, low=0))
        object.__setattr__(self, "samples", integer("samples", self.samples, low=2))
        object.__setattr__(self, "nodes", integer("nodes", self.nodes, low=1))
        object.__setattr__(self, "max_nodes", integer("max_nodes", self.max_nodes, low=1))
        if self.gains not in GAINS:
            raise ParameterError(f"gains must be one of {list(GAINS)}; got {self.gains!r}")

    @cached_property
    def linearizer(self) -> VectorLinearizer:
        """The vectorised linearizer of :attr:`model`."""
        return VectorLinearizer(self.model)

    @property
    def names(self) -> tuple[str, ...]:
        """The parameters with a distribution, in the model's order."""
        return tuple(self.distributions)

    @property
    def zero_width(self) -> bool:
        """Whether every driver has the same parameters."""
        return all(d.zero_width for d in self.distributions.values())

    def point_values(self) -> dict[str, float]:
        """The common parameters of a zero-width population."""
        return {n: d.values[0] if isinstance(d, Fixed) else d.centre for n, d in self.distributions.items()}

    @property
    def nominal(self) -> bool:
        """Whether every driver is the nominal model itself (zero width at the model's values)."""
        values = self.model.values
        return self.zero_width and all(values[n] == x for n, x in self.point_values().items())

    @property
    def _fixed_length(self) -> int:
        return next((len(d.values) for d in self.distributions.values() if isinstance(d, Fixed)), 1)

    def draw(self, n_vehicles: int, seed: int | np.random.Generator | None = None,
             n_runs: int | None = None) -> dict[str, NDArray[np.float64]]:
        """Per-vehicle parameters of vehicles 1..N: shape ``(N,)``, or ``(n_runs, N)``.

        Fixed lists are cycled (the same in every run); random parameters are independent draws
        (``seed``: an int or a Generator; None uses :attr:`seed`).
        """
        n = integer("n_vehicles", n_vehicles, low=1)
        shape = (n,) if n_runs is None else (integer("n_runs", n_runs, low=1), n)
        rng = np.random.default_rng(self.seed if seed is None else seed)
        out = {}
        for name, d in self.distributions.items():
            out[name] = np.broadcast_to(d.cycle(n), shape).copy() if isinstance(d, Fixed) else d.sample(rng, shape)
        return out

    def driver_nodes(self) -> tuple[dict[str, NDArray[np.float64]], NDArray[np.float64]]:
        """Quadrature of ONE driver: parameter values at the nodes and weights summing to 1.

        The tensor product of the Fixed list's equally likely entries (joint) and the
        :attr:`nodes`-point rule of every continuous parameter.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> values, weights = DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7), "beta": Fixed((0.8, 1.0))}).driver_nodes()
        >>> values["beta"].tolist(), round(float(weights.sum()), 12)
        ([0.8, 0.8, 0.8, 1.0, 1.0, 1.0], 1.0)
        """
        length = self._fixed_length
        axes_values: list[dict[str, NDArray[np.float64]]] = [
            {n: np.asarray(d.values) for n, d in self.distributions.items() if isinstance(d, Fixed)}]
        axes_weights = [np.full(length, 1.0 / length)]
        for name, d in self.distributions.items():
            if not isinstance(d, Fixed):
                x, w = d.nodes(1 if d.zero_width else self.nodes)
                axes_values.append({name: x})
                axes_weights.append(w)
        grids = np.meshgrid(*(np.arange(w.size) for w in axes_weights), indexing="ij")
        values = {name: column[index.ravel()] for axis, index in zip(axes_values, grids)
                  for name, column in axis.items()}
        weights = np.prod([w[index.ravel()] for w, index in zip(axes_weights, grids)], axis=0)
        return values, weights

    def sample_drivers(self, rng: np.random.Generator, size: Any) -> dict[str, NDArray[np.float64]]:
        """Independent random drivers (a Fixed list contributes a uniformly drawn entry)."""
        index = rng.integers(0, self._fixed_length, size)
        return {name: (np.asarray(d.values)[index] if isinstance(d, Fixed) else d.sample(rng, size))
                for name, d in self.distributions.items()}

    def linearize(self, v: float, values: Mapping[str, ArrayLike]) -> DriverLinearizations:
        """:meth:`VectorLinearizer.linearize` of the model for the given parameter arrays."""
        return self.linearizer.linearize(v, **values)
