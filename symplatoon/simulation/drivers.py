"""Per-vehicle HDV parameters of the simulator (``hdv_parameters``): checks, equilibria, the seeded draw.

``Simulator.run(..., hdv_parameters=...)`` maps parameter names of ``setup.hdv`` to arrays of
shape ``(N,)`` (every realization) or ``(B, N)`` (one row per realization): the values of
vehicles 1..N. They apply to the human drivers only, the independent HDVs and the HDVs inside
platoons; entries at CAV positions are ignored. The CAVs keep the nominal models: a CACC CAV
its CAV model, a platoon CAV its gain designed on the nominal HDV model (the setup's design)
and, under the ``"add"`` law, the nominal HDV law as its base law, as in the linear analysis
(:func:`symplatoon.criterion.realization.segment_models`).

Each HDV starts at its own equilibrium gap at v* (the vectorized solver of
:class:`symplatoon.models.vectorized.VectorLinearizer`), and a platoon CAV's feedback
``u = -K (x - x*)`` uses each member's own ``s*``. A driver without an equilibrium is an
:class:`~symplatoon.errors.EquilibriumError` naming the vehicle and the realization.

:func:`draw_hdv_parameters` draws a population's drivers for a simulation seed, from a
stream of its own (a spawned ``numpy.random.SeedSequence``): the same seed also places the
CAVs (:func:`~symplatoon.traffic.composition.random_placement`), and both reading one stream would tie
the drivers' parameters to where the CAVs are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..traffic.composition import Decomposition, Role
from ..models.drivers import DriverPopulation
from ..models.vectorized import VectorLinearizer
from ..errors import EquilibriumError, ParameterError
from ..setup import TrafficSetup

__all__ = ["HdvDrivers", "draw_hdv_parameters", "hdv_drivers"]


@dataclass(frozen=True, eq=False)
class HdvDrivers:
    """The per-vehicle HDV parameters of a batch, checked, with every HDV's equilibrium gap.

    Attributes
    ----------
    names : tuple of str
        The parameters that differ from the nominal model at some HDV (model order).
    values : ndarray, shape (B, P, N)
        Their values (the nominal value at CAV positions).
    s_eq : ndarray, shape (B, N)
        Every vehicle's own equilibrium gap at v* (the nominal HDV's at CAV positions).
    linearizer : VectorLinearizer
        Of the setup's HDV model (its lambdified law with parameters as arguments).

    Examples
    --------
    >>> from symplatoon import Topology, decompose
    >>> d = decompose([0, 1, 0, 0], Topology.msl(3))
    >>> drivers = hdv_drivers(TrafficSetup(), {"s_max": [32.0, 99.0, 36.0, 28.0], "alpha": [0.6] * 4}, [d])
    >>> drivers.names, drivers.s_eq.round(6).tolist()  # alpha is nominal; the CAV keeps the nominal 17 m
    (('s_max',), [[17.0, 17.0, 19.0, 15.0]])
    """

    names: tuple[str, ...]
    values: NDArray[np.float64]
    s_eq: NDArray[np.float64]
    linearizer: VectorLinearizer

    def theta(self, rows: NDArray[np.intp]) -> list[Any]:
        """Every model parameter for the realizations ``rows``: a ``(b, N)`` array or the nominal value."""
        nominal = self.linearizer.model.values
        return [self.values[rows, self.names.index(name)] if name in self.names else nominal[name]
                for name in self.linearizer.names]


def _shown(values: Mapping[str, NDArray[np.float64]], index: tuple[int, int]) -> str:
    return ", ".join(f"{name}={a[index]:g}" for name, a in values.items())


def hdv_drivers(setup: TrafficSetup, hdv_parameters: Mapping[str, ArrayLike] | None,
                decompositions: Sequence[Decomposition], linearizer: VectorLinearizer | None = None) -> HdvDrivers | None:
    """Check ``hdv_parameters`` against the batch and solve every HDV's equilibrium (module docs).

    Returns None when there are none or they equal the nominal values at every HDV (the
    homogeneous simulation then runs unchanged). ``linearizer``: a :class:`VectorLinearizer` of
    ``setup.hdv`` to reuse (its lambdified functions), else a new one.

    Raises
    ------
    ParameterError
        Not a mapping, an unknown parameter name, a wrong shape, a non-finite value, or a value
        outside the parameter's range (naming the vehicle and realization).
    EquilibriumError
        An HDV without a unique equilibrium at v* (naming the vehicle and realization).

    Examples
    --------
    >>> from symplatoon import Topology, decompose
    >>> d = decompose([0, 0, 0], Topology.cacc())
    >>> hdv_drivers(TrafficSetup(), {"gamma": [1.0, 1.0, 1.0]}, [d])
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: hdv_parameters: model OVM has no parameter gamma; expected one of ['alpha', 'beta', 's_min', 's_max', 'v_max']
    >>> hdv_drivers(TrafficSetup(), {"v_max": [30.0, 30.0, 12.0]}, [d])
    Traceback (most recent call last):
    ...
    symplatoon.errors.EquilibriumError: hdv_parameters: vehicle 3 of realization 0 (v_max=12) of model OVM has no equilibrium at v = 15 m/s; admissible velocities are 0 < v < 12 m/s
    """
    if hdv_parameters is None:
        return None
    if not isinstance(hdv_parameters, Mapping):
        raise ParameterError("hdv_parameters must be a mapping parameter name -> array of shape (N,) or (B, N); "
                             f"got {type(hdv_parameters).__name__}")
    linearizer = VectorLinearizer(setup.hdv) if linearizer is None else linearizer
    model = setup.hdv
    unknown = sorted(set(hdv_parameters) - set(linearizer.names))
    if unknown:
        raise ParameterError(f"hdv_parameters: model {model.name} has no parameter {', '.join(map(str, unknown))}; "
                             f"expected one of {list(linearizer.names)}")
    rows, n = len(decompositions), decompositions[0].n_vehicles
    roles = np.stack([d.roles for d in decompositions])
    human = (roles == Role.HDV) | (roles == Role.PLATOON_HDV)
    arrays: dict[str, NDArray[np.float64]] = {}
    for name in linearizer.names:  # model order
        if name not in hdv_parameters:
            continue
        try:
            a = np.asarray(hdv_parameters[name], dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"hdv_parameters[{name!r}] must be an array of numbers; "
                                 f"got {hdv_parameters[name]!r}") from None
        if a.shape not in ((n,), (rows, n)):
            raise ParameterError(f"hdv_parameters[{name!r}] must have shape (N,) = ({n},) or (B, N) = ({rows}, {n}); "
                                 f"got {a.shape}")
        a = np.broadcast_to(a, (rows, n))
        if not np.isfinite(a).all():
            b, i = np.argwhere(~np.isfinite(a))[0]
            raise ParameterError(f"hdv_parameters[{name!r}] must be finite; got {a[b, i]} at vehicle {i + 1} of "
                                 f"realization {b}")
        if not np.array_equal(a[human], np.full(int(human.sum()), model.values[name])):
            arrays[name] = np.where(human, a, model.values[name])
    if not arrays:
        return None
    s_eq = np.full((rows, n), setup.hdv_linearization.s_eq)
    s_eq[human] = _equilibria(linearizer, setup.v_eq, {name: a[human] for name, a in arrays.items()},
                              np.argwhere(human), arrays)
    return HdvDrivers(tuple(arrays), np.stack(list(arrays.values()), axis=1), s_eq, linearizer)


def _equilibria(linearizer: VectorLinearizer, v_eq: float, flat: dict[str, NDArray[np.float64]],
                where: NDArray[np.intp], arrays: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
    """Equilibrium gaps of the drivers ``flat`` (at ``where``: realization, vehicle - 1), naming a failing one."""
    try:
        return linearizer.linearize(v_eq, **flat).s_eq
    except (EquilibriumError, ParameterError):
        pass
    low, high = 0, where.shape[0]  # the first failing driver lies in [low, high): halve the range
    while high - low > 1:
        middle = (low + high) // 2
        try:
            linearizer.linearize(v_eq, **{name: a[low:middle] for name, a in flat.items()})
            low = middle
        except (EquilibriumError, ParameterError):
            high = middle
    try:
        linearizer.linearize(v_eq, **{name: a[low:low + 1] for name, a in flat.items()})
    except (EquilibriumError, ParameterError) as exc:
        b, i = (int(x) for x in where[low])
        reason = str(exc).replace(f"driver 0 ({_shown(flat, (low,))}) ", "", 1)
        raise type(exc)(f"hdv_parameters: vehicle {i + 1} of realization {b} ({_shown(arrays, (b, i))}) "
                        f"{reason}") from None
    raise AssertionError("a batch of drivers failed while each of its halves passed")  # pragma: no cover


def draw_hdv_parameters(population: DriverPopulation, n_vehicles: int, seed: int,
                        n_runs: int | None = None) -> dict[str, NDArray[np.float64]]:
    """The drivers of a simulation with placement seed ``seed``: ``population.draw`` on a stream of its own.

    Examples
    --------
    >>> from symplatoon.models.drivers import Uniform
    >>> from symplatoon.models import ovm
    >>> box = DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7)})
    >>> a = draw_hdv_parameters(box, 5, seed=3)["alpha"]
    >>> a.shape, bool(np.array_equal(a, draw_hdv_parameters(box, 5, seed=3)["alpha"]))
    ((5,), True)
    >>> bool(np.array_equal(a, box.draw(5, seed=3)["alpha"]))  # not the placement's stream
    False
    """
    if not isinstance(population, DriverPopulation):
        raise ParameterError(f"population must be a DriverPopulation; got {type(population).__name__}")
    child = np.random.SeedSequence(int(seed)).spawn(1)[0]
    return population.draw(n_vehicles, seed=np.random.default_rng(child), n_runs=n_runs)
