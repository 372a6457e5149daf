"""The ring road: N vehicles on a closed loop of length L, and its linear model.

Vehicle ``i`` follows vehicle ``i - 1`` and vehicle ``0`` follows vehicle ``N - 1`` (0-based
positions, the convention of soc-ucsd/mixed-traffic with its 1-based indices shifted by one).
The state stacks the per-vehicle error states ``x = [s~_0, v~_0, s~_1, v~_1, ...]``; the HDV rows
are the open chain's (:func:`~symplatoon.traffic.plant.vehicle_chain`, the one place they are
written) closed by the wrap-around of vehicle 0 onto vehicle ``N - 1``. A CAV's law is
``"replace"`` (``dv/dt = u``, as in mixed-traffic) or ``"add"`` (``dv/dt = HDV law + u``).

**Equilibrium.** Every vehicle drives at the same ``v*``; vehicle ``i`` keeps its own equilibrium
gap ``s*_i = S_i(v*)`` (its driver's model), and ``sum_i s*_i + N * vehicle_length = L``. Given
``L`` (the physical question), ``v*`` solves that sum (one unknown, by Brent's method; for identical
drivers it is ``s* = L / N - vehicle_length`` and ``v* = V(s*)``); given ``s_eq`` (the nominal
driver's gap) or ``v_eq``, ``L`` follows. A CAV under ``"replace"`` has no gap of its own at
equilibrium (any gap is one): it keeps the nominal driver's ``S(v*)``.

**The conserved mode.** ``d/dt sum_i s~_i = sum_i (v~_{i-1} - v~_i) = 0`` on a ring, whatever the
laws and the control: the total spacing is conserved, ``A`` has the left eigenvector
:meth:`RingPlant.conserved_direction` at ``lambda = 0``, and no input or velocity disturbance
reaches it. It is a fact of the geometry, not a stability verdict, and every analysis leaves it out.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import EquilibriumError, ParameterError
from ..models.base import CarFollowingModel, Linearization
from ..models.ovm import ovm
from ..traffic.plant import vehicle_chain
from ..traffic.topology import CAV_LAWS

__all__ = ["RingRoad", "RingEquilibrium", "RingPlant", "ReducedRing"]


def _positions(cav_positions: Any, n: int) -> tuple[int, ...]:
    try:
        values = tuple(cav_positions)
    except TypeError:
        raise ParameterError(f"cav_positions must be a sequence of integers; got {cav_positions!r}") from None
    positions = tuple(integer("CAV position", p, low=0, high=n - 1) for p in values)
    repeated = sorted({p for p in positions if positions.count(p) > 1})
    if repeated:
        raise ParameterError(f"cav_positions must be distinct; got {list(positions)} (repeated: {repeated})")
    return tuple(sorted(positions))


def _per_vehicle_parameters(model: CarFollowingModel, values: Mapping[str, Any], n: int) -> dict[str, tuple[float, ...]]:
    if not isinstance(values, Mapping):
        raise ParameterError(f"hdv_parameters must be a mapping name -> {n} values; got {values!r}")
    known = set(model.values)
    out: dict[str, tuple[float, ...]] = {}
    for name, column in values.items():
        if name not in known:
            raise ParameterError(f"hdv_parameters: model {model.name} has no parameter {name!r}; "
                                 f"expected one of {sorted(known)}")
        array = np.atleast_1d(np.asarray(column, dtype=float))
        if array.shape != (n,):
            raise ParameterError(f"hdv_parameters[{name!r}] must hold {n} values (one per vehicle); got shape {array.shape}")
        out[name] = tuple(float(real(f"hdv_parameters[{name!r}]", x)) for x in array)
    return out


@dataclass(frozen=True)
class RingEquilibrium:
    """The ring's equilibrium: one velocity, one gap per vehicle, the ring's length.

    Attributes
    ----------
    v_eq : float
        Common velocity, m/s.
    spacings : tuple of float
        Equilibrium gap of every vehicle (bumper to bumper), m.
    length : float
        Ring length ``sum(spacings) + N * vehicle_length``, m.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> eq = RingRoad(4, hdv=ovm(), hdv_parameters={"s_max": [32, 32, 34, 34]}, v_eq=15.0).equilibrium
    >>> [round(s, 6) for s in eq.spacings], round(eq.length, 6), round(eq.s_eq, 6)
    ([17.0, 17.0, 18.0, 18.0], 90.0, 17.5)
    """

    v_eq: float
    spacings: tuple[float, ...]
    length: float

    @property
    def s_eq(self) -> float:
        """The mean equilibrium gap ``(L - N vehicle_length) / N``, m (every gap, for identical drivers)."""
        return float(np.mean(self.spacings))


@dataclass(frozen=True, eq=False)
class ReducedRing:
    """The ring on the invariant subspace ``sum_i s~_i = 0``: every mode but the conserved one.

    ``x = T z`` and ``z = E x``: ``z`` is ``x`` without the last gap ``s~_{N-1}``, which is
    ``-sum_{i<N-1} s~_i`` on the subspace. Since ``d' A = 0`` for the conserved direction ``d``, the
    subspace ``d' x = 0`` is invariant; the eigenvalues of ``A`` are those of ``A_r = E A T`` and the
    conserved ``0`` (the quotient). The inputs and the velocity disturbances never leave the subspace.

    Attributes
    ----------
    A, B, B1 : ndarray
        ``E A T`` (2N-1, 2N-1), ``E B``, ``E B1``.
    T : ndarray (2N, 2N-1)
        Reduced to full coordinates.
    E : ndarray (2N-1, 2N)
        Full to reduced coordinates (``E T = I``).

    Examples
    --------
    >>> import numpy as np
    >>> plant = RingRoad(6, (0,), s_eq=17.0).plant
    >>> reduced = plant.reduced()
    >>> reduced.A.shape, bool(np.allclose(reduced.E @ reduced.T, np.eye(11)))
    ((11, 11), True)
    >>> # det(sI - A) = s det(sI - A_r): the characteristic polynomials differ by the conserved root
    >>> bool(np.allclose(np.poly(plant.A), np.append(np.poly(reduced.A), 0.0), atol=1e-9))
    True
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    B1: NDArray[np.float64]
    T: NDArray[np.float64]
    E: NDArray[np.float64]

    def full_gain(self, K_reduced: ArrayLike) -> NDArray[np.float64]:
        """A full-state gain ``K = K_r E`` acting as ``K_r`` on the subspace (zero on the dropped gap)."""
        return np.asarray(K_reduced, dtype=float) @ self.E

    def reduced_gain(self, K: ArrayLike) -> NDArray[np.float64]:
        """``K T``: what a full-state gain does on the subspace (its part along the conserved mode never acts)."""
        return np.asarray(K, dtype=float) @ self.T


@dataclass(frozen=True, eq=False)
class RingPlant:
    """Linear ring ``dx/dt = A x + B u + B1 w``: ``w`` is a velocity disturbance on every vehicle.

    Attributes
    ----------
    A : ndarray (2N, 2N)
        Open-loop dynamics of the ring (CAV rows by their law, without the input).
    B : ndarray (2N, n_cav)
        Column ``j`` drives the velocity row of the ``j``-th CAV (in :attr:`cav_positions` order).
    B1 : ndarray (2N, N)
        Column ``i`` is the velocity disturbance of vehicle ``i``.
    cav_positions : tuple of int
        The CAVs' positions.
    linearizations : tuple of Linearization
        Every vehicle's linearization at the ring's equilibrium (a CAV's is its driver's, used by
        its rows only under ``"add"``).

    Examples
    --------
    The total spacing is conserved: ``[1, 0, 1, 0, ...]`` is a left null vector of ``A``, ``B`` and ``B1``:

    >>> import numpy as np
    >>> plant = RingRoad(5, (2,), s_eq=17.0).plant
    >>> d = plant.conserved_direction()
    >>> float(np.abs(d @ plant.A).max()), float(np.abs(d @ plant.B).max()), float(np.abs(d @ plant.B1).max())
    (0.0, 0.0, 0.0)
    >>> plant.B[:, 0].nonzero()[0].tolist(), plant.A[5].tolist() == [0.0] * 10   # CAV 2: dv/dt = u
    ([5], True)
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    B1: NDArray[np.float64]
    cav_positions: tuple[int, ...]
    linearizations: tuple[Linearization, ...]

    @property
    def n_vehicles(self) -> int:
        """N."""
        return len(self.linearizations)

    @property
    def n_states(self) -> int:
        """2N."""
        return 2 * self.n_vehicles

    def conserved_direction(self) -> NDArray[np.float64]:
        """The left null vector ``[1, 0, 1, 0, ...]`` of ``A`` (and of ``B'``, ``B1'``): the total spacing."""
        direction = np.zeros(self.n_states)
        direction[0::2] = 1.0
        return direction

    def reduced(self) -> ReducedRing:
        """The ring without its conserved mode (:class:`ReducedRing`)."""
        n = self.n_states
        keep = np.r_[0:n - 2, n - 1]
        E = np.eye(n)[keep]
        T = E.T.copy()
        T[n - 2, 0:n - 2:2] = -1.0  # s~_{N-1} = -(s~_0 + ... + s~_{N-2})
        rows = self.A[keep]  # E A T by slicing, O(N^2) (the products with E and T only pick and subtract)
        A = rows[:, keep]
        A[:, 0:n - 2:2] -= rows[:, [n - 2]]
        return ReducedRing(A=A, B=self.B[keep], B1=self.B1[keep], T=T, E=E)

    def closed_loop_matrix(self, K: ArrayLike) -> NDArray[np.float64]:
        """``A - B K`` for ``u = -K x`` (``K`` of shape ``(n_cav, 2N)``).

        Raises
        ------
        ParameterError
            ``K`` of the wrong shape, or not finite.
        """
        try:
            gain = np.asarray(K, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"gain K must be a numeric array; got {K!r}") from None
        shape = (self.B.shape[1], self.n_states)
        if gain.shape != shape:
            raise ParameterError(f"gain K must have shape {shape} (one row per CAV); got {gain.shape}")
        if not np.all(np.isfinite(gain)):
            raise ParameterError("gain K must be finite; got a NaN or infinity")
        return self.A - self.B @ gain


@dataclass(frozen=True)
class RingRoad:
    """N vehicles on a ring: who is a CAV, which drivers, and which equilibrium.

    Give exactly one of ``length`` (with ``vehicle_length``), ``s_eq`` or ``v_eq``.

    Parameters
    ----------
    n_vehicles : int
        N >= 2.
    cav_positions : sequence of int
        Distinct positions in ``0 .. N - 1`` (empty: the HDV-only ring).
    hdv : CarFollowingModel
        The nominal driver (default: the paper's OVM).
    length : float, optional
        Ring length L, m.
    s_eq : float, optional
        The nominal driver's equilibrium gap, m.
    v_eq : float, optional
        The equilibrium velocity, m/s.
    vehicle_length : float
        m (default 5).
    cav_law : {"replace", "add"}
        The CAVs' law.
    hdv_parameters : mapping, optional
        Per-vehicle parameters: name -> N values, vehicle 0 first (heterogeneous drivers; a
        :meth:`~symplatoon.models.drivers.DriverPopulation.draw` fits here). The others keep ``hdv``'s.

    Examples
    --------
    Flow's ring (22 IDM drivers on 230 m) and mixed-traffic's (OVM, s* = 20 m, two CAVs):

    >>> from symplatoon.models import idm, ovm
    >>> flow = RingRoad(22, hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    >>> round(flow.equilibrium.s_eq, 4), round(flow.equilibrium.v_eq, 4)
    (5.4545, 3.4541)
    >>> ring = RingRoad(8, (3, 7), hdv=ovm(s_min=5, s_max=35), s_eq=20.0)
    >>> round(ring.equilibrium.v_eq, 9), round(ring.equilibrium.length, 9), ring.plant.B.shape
    (15.0, 200.0, (16, 2))
    >>> RingRoad(3, hdv=ovm(), length=10.0)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: length L = 10 m is too short for 3 vehicles of 5 m: it must exceed 15 m
    """

    n_vehicles: int
    cav_positions: Sequence[int] = ()
    hdv: CarFollowingModel = field(default_factory=ovm)
    length: float | None = None
    s_eq: float | None = None
    v_eq: float | None = None
    vehicle_length: float = 5.0
    cav_law: Literal["replace", "add"] = "replace"
    hdv_parameters: Mapping[str, Sequence[float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = integer("n_vehicles", self.n_vehicles, low=2)
        object.__setattr__(self, "n_vehicles", n)
        object.__setattr__(self, "cav_positions", _positions(self.cav_positions, n))
        if not isinstance(self.hdv, CarFollowingModel):
            raise ParameterError(f"hdv must be a CarFollowingModel; got {type(self.hdv).__name__}")
        if self.cav_law not in CAV_LAWS:
            raise ParameterError(f"cav_law must be one of {list(CAV_LAWS)}; got {self.cav_law!r}")
        object.__setattr__(self, "vehicle_length", real("vehicle_length", self.vehicle_length, low=0.0))
        given = [name for name in ("length", "s_eq", "v_eq") if getattr(self, name) is not None]
        if len(given) != 1:
            raise ParameterError(f"give exactly one of length, s_eq, v_eq; got {given or 'none'}")
        name = given[0]
        object.__setattr__(self, name, real(name, getattr(self, name), low=0.0, low_open=True))
        if self.length is not None and self.length <= n * self.vehicle_length:
            raise ParameterError(f"length L = {self.length:g} m is too short for {n} vehicles of "
                                 f"{self.vehicle_length:g} m: it must exceed {n * self.vehicle_length:g} m")
        object.__setattr__(self, "hdv_parameters", _per_vehicle_parameters(self.hdv, self.hdv_parameters, n))

    @property
    def is_cav(self) -> tuple[bool, ...]:
        """Per position, whether the vehicle is a CAV."""
        return tuple(i in self.cav_positions for i in range(self.n_vehicles))

    @cached_property
    def drivers(self) -> tuple[CarFollowingModel, ...]:
        """Every vehicle's car-following model (the nominal one where no per-vehicle value is given)."""
        if not self.hdv_parameters:
            return (self.hdv,) * self.n_vehicles
        return tuple(self.hdv.with_parameters(**{k: column[i] for k, column in self.hdv_parameters.items()})
                     for i in range(self.n_vehicles))

    def with_cav_positions(self, cav_positions: Sequence[int]) -> RingRoad:
        """The same road and drivers with the CAVs at ``cav_positions`` (the drivers' models shared, not rebuilt).

        Examples
        --------
        >>> ring = RingRoad(6, (0,), s_eq=17.0, hdv_parameters={"s_max": [32, 33, 34, 35, 36, 37]})
        >>> moved = ring.with_cav_positions((4, 2))
        >>> moved.cav_positions, moved.drivers is ring.drivers
        ((2, 4), True)
        """
        moved = replace(self, cav_positions=cav_positions)
        moved.__dict__["drivers"] = self.drivers  # where cached_property keeps it
        return moved

    def _gap_models(self) -> tuple[CarFollowingModel, ...]:
        """The model whose ``S(v*)`` sets each vehicle's gap (a ``"replace"`` CAV keeps the nominal one)."""
        return tuple(self.hdv if (cav and self.cav_law == "replace") else model
                     for model, cav in zip(self.drivers, self.is_cav))

    @cached_property
    def equilibrium(self) -> RingEquilibrium:
        """The equilibrium (see the module notes).

        Raises
        ------
        EquilibriumError
            No equilibrium at the given length, gap or velocity.
        """
        models = self._gap_models()
        n, ell = self.n_vehicles, self.vehicle_length
        if self.v_eq is not None:
            v = self.v_eq
        elif self.s_eq is not None:
            v = self.hdv.equilibrium_velocity(self.s_eq)
        elif len(set(map(id, models))) == 1:
            s = self.length / n - ell
            try:
                v = self.hdv.equilibrium_velocity(s)
            except EquilibriumError as exc:
                raise EquilibriumError(f"no equilibrium on a ring of L = {self.length:g} m with {n} vehicles of "
                                       f"{ell:g} m (gap s* = {s:g} m): {exc}") from None
            return RingEquilibrium(v, (s,) * n, float(self.length))
        else:
            v = self._velocity_for_length(models)
        gaps = {id(m): float(m.equilibrium_spacing(v)) for m in {id(m): m for m in models}.values()}
        if self.s_eq is not None:  # the nominal driver keeps the gap given, not its round trip through V(s)
            gaps[id(self.hdv)] = self.s_eq
        spacings = tuple(gaps[id(m)] for m in models)
        return RingEquilibrium(float(v), spacings, float(sum(spacings) + n * ell))

    def _velocity_for_length(self, models: tuple[CarFollowingModel, ...]) -> float:
        """``v*`` with ``sum_i S_i(v*) = L - N vehicle_length`` (heterogeneous drivers)."""
        from scipy.optimize import brentq

        target = float(self.length) - self.n_vehicles * self.vehicle_length
        low = max(m.velocity_interval[0] for m in models)
        high = min(m.velocity_interval[1] for m in models)
        span = high - low
        a, b = low + 1e-9 * span, high - 1e-9 * span

        def excess(v: float) -> float:
            return sum(m.equilibrium_spacing(v) for m in models) - target

        try:
            fa, fb = excess(a), excess(b)
        except EquilibriumError as exc:
            raise EquilibriumError(f"no equilibrium on a ring of L = {self.length:g} m: {exc}") from None
        if fa * fb > 0:
            raise EquilibriumError(f"no equilibrium on a ring of L = {self.length:g} m with these drivers: the total "
                                   f"gap {target:g} m lies outside [{fa + target:g}, {fb + target:g}] m, the range of "
                                   f"sum S_i(v) for {low:g} < v < {high:g} m/s")
        return float(brentq(excess, a, b, xtol=1e-13, rtol=1e-15))

    @cached_property
    def linearizations(self) -> tuple[Linearization, ...]:
        """Every vehicle's linearization at the equilibrium velocity."""
        v = self.equilibrium.v_eq
        cache = {id(m): m.linearize(v) for m in {id(m): m for m in self.drivers}.values()}  # once per model
        return tuple(cache[id(m)] for m in self.drivers)

    @cached_property
    def plant(self) -> RingPlant:
        """The linear ring (matrices A, B, B1)."""
        n = self.n_vehicles
        alphas = [[lin.alphas[k] for lin in self.linearizations] for k in range(3)]
        chain, head, _ = vehicle_chain(n, *alphas)
        A = np.array(chain, dtype=float)
        A[0:2, 2 * n - 1] = np.asarray(head[:2], dtype=float)  # vehicle 0 follows vehicle N - 1
        B = np.zeros((2 * n, len(self.cav_positions)))
        for j, i in enumerate(self.cav_positions):
            B[2 * i + 1, j] = 1.0
            if self.cav_law == "replace":
                A[2 * i + 1, :] = 0.0
        B1 = np.zeros((2 * n, n))
        B1[1::2, :] = np.eye(n)
        return RingPlant(A=A, B=B, B1=B1, cav_positions=tuple(self.cav_positions),
                         linearizations=self.linearizations)
