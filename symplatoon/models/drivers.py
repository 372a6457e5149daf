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
- every driver's equilibrium and linearization at the common v*, vectorized over drivers
  (:class:`~symplatoon.models.vectorized.VectorLinearizer`: the symbolic acceleration and its
  partial derivatives are lambdified once with the parameters as arguments).

**Fixed lists are cycled**: vehicle ``i`` (1-based) gets entry ``(i - 1) mod L``; every Fixed
list of a population has the same length ``L``, and the lists are joint (vehicle ``i`` takes
the ``i``-th entry of each), so in the criterion they form an empirical distribution of ``L``
equally likely drivers. Random parameters are independent of each other and of the lists.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import ParameterError
from .base import CarFollowingModel
from .vectorized import DriverLinearizations, VectorLinearizer, _check_names

__all__ = ["Fixed", "Uniform", "Normal", "Distribution", "DriverPopulation", "GAINS"]

#: How the platoon gains meet the drivers (:class:`DriverPopulation` ``gains``).
GAINS = ("nominal", "per-realization")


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
    def center(self) -> float:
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
    def center(self) -> float:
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
    gains : {"nominal", "per-realization"}
        ``"nominal"``: every platoon's gain is designed once, on the nominal model.
        ``"per-realization"``: each node or sample of a platoon (and each platoon of a realization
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
    symplatoon.errors.ParameterError: gains must be one of ['nominal', 'per-realization']; got 'own'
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
        """The vectorized linearizer of :attr:`model`."""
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
        return {n: d.values[0] if isinstance(d, Fixed) else d.center for n, d in self.distributions.items()}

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
        """:meth:`~symplatoon.models.vectorized.VectorLinearizer.linearize` of the model for the given parameter arrays."""
        return self.linearizer.linearize(v, **values)
