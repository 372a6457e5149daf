"""Traffic composition: a CAV placement -> mixed platoons, independent CAVs and independent HDVs.

One function, :func:`decompose`, turns a boolean CAV placement of vehicles ``1..N`` (vehicle 0
is the head vehicle, neither CAV nor HDV) into sub-systems by the topology's rule
(:meth:`symplatoon.traffic.topology.Topology.claims`). The nonlinear simulator and the exact linear
analysis of one realization both call it; this module imports neither of them.

The sub-systems partition ``1..N`` into consecutive blocks, each driven only by the vehicle
ahead of it, so the head-to-tail transfer function of a realization is the product of the
sub-systems' transfer functions. With independent Bernoulli(p) placements, the expected
number of sub-systems of each kind per vehicle is :meth:`Topology.weights` (up to end effects
of the finite string).
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, penetration
from ..errors import ParameterError
from .topology import Platoon, SubsystemKey, Topology

__all__ = ["Role", "Decomposition", "decompose", "random_placement", "generator"]


class Role(enum.IntEnum):
    """What a vehicle is in a decomposition.

    Examples
    --------
    >>> [Role(r).name for r in decompose([1, 0, 0, 1, 1, 0], Topology.mpf(6)).roles]
    ['CAV', 'PLATOON_HDV', 'PLATOON_HDV', 'PLATOON_CAV', 'CAV', 'HDV']
    >>> int(Role.PLATOON_CAV)
    3
    """

    HDV = 0  #: independent HDV (eq. 20)
    PLATOON_HDV = 1  #: HDV inside a mixed platoon
    CAV = 2  #: independent CAV, CACC (eq. 22)
    PLATOON_CAV = 3  #: the CAV of a mixed platoon (u = -K x)


def _readonly(array: NDArray[Any]) -> NDArray[Any]:
    array = np.array(array, copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Decomposition:
    """The sub-systems of one CAV placement (built by :func:`decompose`).

    Vehicle indices are 1-based (vehicle 0 is the head); arrays are indexed by ``vehicle - 1``.

    Attributes
    ----------
    topology : Topology
    cav : ndarray of bool, shape (N,)
        The placement.
    roles : ndarray of int8, shape (N,)
        :class:`Role` of every vehicle.
    platoon_cav, platoon_ahead, platoon_behind : ndarray of int, shape (P,)
        Per mixed platoon, front to back: its CAV and the HDVs it claims ahead of and behind it.

    Examples
    --------
    >>> d = decompose([0, 0, 1, 0, 1, 1, 0, 0, 0], Topology.mpf(3))
    >>> d.topology.name, d.n_vehicles, d.describe()
    ('MPF', 9, 'ppPpPChhh')
    >>> d.platoon_cav.tolist(), d.platoon_first.tolist(), d.platoon_size.tolist()
    ([3, 5], [1, 4], [3, 2])
    >>> {str(k): v for k, v in d.counts().items()}, d.roles.flags.writeable
    ({'hdv': 3, 'cav': 1, '1C0': 1, '2C0': 1}, False)
    """

    topology: Topology
    cav: NDArray[np.bool_] = field(repr=False)
    roles: NDArray[np.int8] = field(repr=False)
    platoon_cav: NDArray[np.int64] = field(repr=False)
    platoon_ahead: NDArray[np.int64] = field(repr=False)
    platoon_behind: NDArray[np.int64] = field(repr=False)

    def __post_init__(self) -> None:
        n = self.cav.shape[0]
        if self.roles.shape != (n,) or not (self.platoon_cav.shape == self.platoon_ahead.shape
                                            == self.platoon_behind.shape):
            raise ParameterError("decomposition arrays have inconsistent shapes; build it with decompose()")
        for name in ("cav", "roles", "platoon_cav", "platoon_ahead", "platoon_behind"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def n_vehicles(self) -> int:
        """N, the vehicles behind the head."""
        return int(self.cav.shape[0])

    @property
    def platoon_first(self) -> NDArray[np.int64]:
        """Front vehicle of every mixed platoon."""
        return self.platoon_cav - self.platoon_ahead

    @property
    def platoon_size(self) -> NDArray[np.int64]:
        """Vehicles of every mixed platoon."""
        return self.platoon_ahead + self.platoon_behind + 1

    @property
    def platoon_shapes(self) -> tuple[Platoon, ...]:
        """:class:`~symplatoon.traffic.topology.Platoon` of every mixed platoon, front to back."""
        law = self.topology.cav_law
        return tuple(Platoon(i, j, law) for i, j in zip(self.platoon_ahead.tolist(), self.platoon_behind.tolist()))

    def subsystems(self) -> tuple[tuple[int, SubsystemKey], ...]:
        """``(first vehicle, key)`` of every sub-system in string order (front to back).

        Examples
        --------
        >>> [(first, str(key)) for first, key in decompose([0, 1, 1, 0, 0], Topology.msl(3)).subsystems()]
        [(1, 'hdv'), (2, 'cav'), (3, '0C2+')]
        """
        items: list[tuple[int, SubsystemKey]] = list(zip(self.platoon_first.tolist(), self.platoon_shapes))
        for role, key in ((Role.HDV, "hdv"), (Role.CAV, "cav")):
            items.extend((int(i) + 1, key) for i in np.flatnonzero(self.roles == role))
        return tuple(sorted(items, key=lambda item: item[0]))

    def counts(self) -> dict[SubsystemKey, int]:
        """Number of sub-systems of every kind of the topology (zeros included).

        Examples
        --------
        >>> {str(k): v for k, v in decompose([0, 0, 1, 1, 0, 0, 0, 1], Topology.mpf(3)).counts().items()}
        {'hdv': 1, 'cav': 1, '1C0': 0, '2C0': 2}
        """
        shapes = Counter(self.platoon_shapes)
        table: dict[SubsystemKey, int] = {"hdv": int(np.count_nonzero(self.roles == Role.HDV)),
                                          "cav": int(np.count_nonzero(self.roles == Role.CAV))}
        table.update({shape: shapes.get(shape, 0) for shape in self.topology.platoons})
        return table

    def frequencies(self) -> dict[SubsystemKey, float]:
        """:meth:`counts` divided by N: the empirical counterpart of :meth:`Topology.weights`."""
        return {key: count / self.n_vehicles for key, count in self.counts().items()}

    def describe(self) -> str:
        """One character per vehicle: ``h`` independent HDV, ``p`` platoon HDV, ``C`` independent CAV, ``P`` platoon CAV.

        Examples
        --------
        >>> decompose([1, 0, 0, 1, 1, 0], Topology.mpf(6)).describe()
        'CppPCh'
        """
        return "".join("hpCP"[r] for r in self.roles.tolist())


def _placement(cav: ArrayLike) -> NDArray[np.bool_]:
    array = np.asarray(cav)
    if array.ndim != 1 or array.size < 1:
        raise ParameterError(f"CAV placement must be a non-empty 1-D sequence of booleans; got shape {array.shape}")
    if array.dtype != np.bool_:
        if not np.issubdtype(array.dtype, np.number) or not np.all((array == 0) | (array == 1)):
            raise ParameterError("CAV placement must contain only booleans (or 0/1)")
        array = array.astype(bool)
    return array


def decompose(cav: ArrayLike, topology: Topology) -> Decomposition:
    """Split a CAV placement into sub-systems by the topology's rule (:meth:`Topology.claims`).

    Parameters
    ----------
    cav : sequence of bool, length N
        ``cav[i]`` tells whether vehicle ``i + 1`` is a CAV (vehicle 0, the head, is not listed).
    topology : Topology

    Examples
    --------
    >>> cav = [0, 0, 1, 0, 1, 1, 0, 0, 0]
    >>> decompose(cav, Topology.mpf(3)).describe(), decompose(cav, Topology.msl(3)).describe()
    ('ppPpPChhh', 'hhPpCPpph')
    >>> decompose(cav, Topology.lcc(1, 1)).describe()
    'hpPpCPphh'
    """
    cav = _placement(cav)
    if not isinstance(topology, Topology):
        raise ParameterError(f"topology must be a Topology; got {type(topology).__name__}")
    positions = (np.flatnonzero(cav) + 1).astype(np.int64)
    ahead, behind = topology.claims(positions, cav.size)
    grouped = ahead + behind > 0
    roles = np.full(cav.size, Role.HDV, dtype=np.int8)
    members = np.concatenate([np.arange(c - i, c + j + 1) for c, i, j
                              in zip(positions[grouped], ahead[grouped], behind[grouped])] or [np.zeros(0, int)])
    roles[members - 1] = Role.PLATOON_HDV
    roles[positions[~grouped] - 1] = Role.CAV
    roles[positions[grouped] - 1] = Role.PLATOON_CAV
    return Decomposition(topology, cav, roles, positions[grouped], ahead[grouped], behind[grouped])


def random_placement(n_vehicles: int, p: float, *, seed: int | np.random.Generator,
                     n_runs: int | None = None,
                     method: Literal["count", "bernoulli"] = "count") -> NDArray[np.bool_]:
    """Random CAV placements at penetration ``p``.

    Parameters
    ----------
    n_vehicles : int
        N, the vehicles behind the head.
    p : float
        Penetration rate in [0, 1].
    seed : int or numpy.random.Generator
        The only source of randomness.
    n_runs : int, optional
        Number of placements; the result has shape ``(n_runs, N)``, or ``(N,)`` when None.
    method : {"count", "bernoulli"}
        ``"count"``: exactly ``round(p N)`` CAVs at uniformly random positions (half-up rounding);
        ``"bernoulli"``: every vehicle independently a CAV with probability ``p``.

    Examples
    --------
    >>> int(random_placement(100, 0.2, seed=1).sum())
    20
    >>> random_placement(10, 0.3, seed=7, n_runs=2).shape
    (2, 10)
    """
    n = integer("n_vehicles", n_vehicles, low=1)
    p = penetration(p)
    runs = 1 if n_runs is None else integer("n_runs", n_runs, low=1)
    rng = generator(seed)
    if method == "count":
        k = int(math.floor(p * n + 0.5))
        order = np.argsort(rng.random((runs, n)), axis=1, kind="stable")
        placement = np.zeros((runs, n), dtype=bool)
        np.put_along_axis(placement, order[:, :k], True, axis=1)
    elif method == "bernoulli":
        placement = rng.random((runs, n)) < p
    else:
        raise ParameterError(f"method must be 'count' or 'bernoulli'; got {method!r}")
    return placement[0] if n_runs is None else placement


def generator(seed: int | np.random.Generator) -> np.random.Generator:
    """``seed`` itself when it is a Generator, else ``numpy.random.default_rng(seed)`` (``seed >= 0``).

    Examples
    --------
    >>> float(generator(3).random()) == float(generator(generator(3)).random())
    True
    """
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(integer("seed", seed, low=0))
