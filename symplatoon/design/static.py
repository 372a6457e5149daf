"""Static LCC gains: the law ``u = sum_v (mu_v s~_v + k_v v~_v)`` of leading cruise control, with the vehicle ids it names."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validation import integer, real
from ..errors import ParameterError
from ..traffic.plant import PlatoonPlant
from ..traffic.topology import Platoon

__all__ = ['StaticGainDesign', 'state_index', 'vehicle_ids']


def vehicle_ids(platoon: Platoon) -> range:
    """The vehicle ids of an LCC sub-system, ``-ahead .. behind`` (``0`` is the CAV).

    Examples
    --------
    >>> list(vehicle_ids(Platoon(2, 1, "add")))
    [-2, -1, 0, 1]
    """
    return range(-platoon.ahead, platoon.behind + 1)


def state_index(platoon: Platoon, vehicle: int, *, option: str = "vehicle id") -> tuple[int, int]:
    """The state indices ``(s~, v~)`` of vehicle ``vehicle`` (an id, see :func:`vehicle_ids`).

    Examples
    --------
    >>> state_index(Platoon(2, 2, "add"), -2), state_index(Platoon(2, 2, "add"), 1)
    ((0, 1), (6, 7))
    >>> state_index(Platoon(2, 2, "add"), 3)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: vehicle id 3 is outside the platoon 2C2+: expected an id in -2..2 (-2..-1 ahead, 0 the CAV, 1..2 behind)
    """
    vehicle = integer(option, vehicle)
    if not -platoon.ahead <= vehicle <= platoon.behind:
        raise ParameterError(f"{option} {vehicle} is outside the platoon {platoon}: expected an id in "
                             f"{-platoon.ahead}..{platoon.behind} ({_id_legend(platoon)})")
    position = vehicle + platoon.ahead
    return 2 * position, 2 * position + 1


def _id_legend(platoon: Platoon) -> str:
    parts = []
    if platoon.ahead:
        parts.append(f"{-platoon.ahead}..-1 ahead")
    parts.append("0 the CAV")
    if platoon.behind:
        parts.append(f"1..{platoon.behind} behind")
    return ", ".join(parts)


@dataclass(frozen=True)
class StaticGainDesign:
    """The LCC static-gain law ``u = sum_v (mu_v s~_v + k_v v~_v)`` added to the CAV's HDV law.

    A :class:`~symplatoon.design.lqr.Design`: calling it on a plant of shape ``Platoon(i, j, "add")``
    returns ``K`` with ``u = -K x`` (``K = -[.. mu_v, k_v ..]``).

    Parameters
    ----------
    gains : mapping of int to (float, float)
        Vehicle id (``-i..j``, see :func:`vehicle_ids`) -> ``(mu, k)``; vehicles not named get 0.
        Stored as a sorted tuple of ``(id, mu, k)``.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> plant = assemble(Platoon(2, 2, "add"), ovm().linearize(15.0))
    >>> design = StaticGainDesign({-2: (1.0, -1.0)})
    >>> design.gains, design(plant).tolist()
    (((-2, 1.0, -1.0),), [[-1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    >>> StaticGainDesign({3: (1.0, 0.0)})(plant)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: gains: vehicle id 3 is outside the platoon 2C2+: expected an id in -2..2 (-2..-1 ahead, 0 the CAV, 1..2 behind)
    """

    gains: Any = ()

    def __post_init__(self) -> None:
        items: Iterable[Any] = self.gains.items() if isinstance(self.gains, Mapping) else self.gains
        table: dict[int, tuple[float, float]] = {}
        for item in items:
            if isinstance(self.gains, Mapping):
                vehicle, pair = item
            else:
                if len(item) != 3:
                    raise ParameterError(f"gains: expected (id, mu, k) triples; got {item!r}")
                vehicle, pair = item[0], item[1:]
            vehicle = integer("gains: vehicle id", vehicle)
            if len(tuple(pair)) != 2:
                raise ParameterError(f"gains: vehicle {vehicle} needs (mu, k); got {pair!r}")
            if vehicle in table:
                raise ParameterError(f"gains: vehicle id {vehicle} is given twice; give each vehicle once")
            mu, k = pair
            table[vehicle] = (real(f"gains: mu of vehicle {vehicle}", mu), real(f"gains: k of vehicle {vehicle}", k))
        object.__setattr__(self, "gains", tuple((v, *table[v]) for v in sorted(table)))

    def without(self, vehicle: int) -> StaticGainDesign:
        """The same law with vehicle ``vehicle``'s gains removed.

        Examples
        --------
        >>> StaticGainDesign({-1: (0.5, 0.1), 1: (0.0, 2.0)}).without(1).gains
        ((-1, 0.5, 0.1),)
        """
        return StaticGainDesign(tuple(g for g in self.gains if g[0] != vehicle))

    def row(self, platoon: Platoon) -> NDArray[np.float64]:
        """The LCC gain row ``g`` with ``u = g x`` (so ``K = -g``), length ``2 (i + j + 1)``.

        Examples
        --------
        >>> StaticGainDesign({0: (0.2, -0.3)}).row(Platoon(1, 0, "add")).tolist()
        [0.0, 0.0, 0.2, -0.3]
        """
        g = np.zeros(2 * platoon.size)
        for vehicle, mu, k in self.gains:
            s, v = state_index(platoon, vehicle, option="gains: vehicle id")
            g[s], g[v] = mu, k
        return g

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        _check_plant(plant)
        return 0.0 - self.row(plant.platoon).reshape(1, -1) + 0.0


def _check_plant(plant: Any) -> None:
    if not isinstance(plant, PlatoonPlant):
        raise ParameterError(f"plant must be a PlatoonPlant; got {type(plant).__name__}")
    if plant.platoon.cav_law != "add":
        raise ParameterError(f"the LCC static-gain law adds to the CAV's HDV law: expected a platoon with "
                             f"cav_law 'add'; got {plant.platoon}")
