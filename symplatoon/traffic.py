"""Traffic composition: a CAV placement -> mixed platoons, independent CAVs and independent HDVs.

One function, :func:`decompose`, turns a boolean CAV placement of vehicles ``1..N`` (vehicle 0
is the head vehicle, neither CAV nor HDV) into the sub-systems of Sec. II-A. The simulator and
the exact linear analysis of one realisation both call it.

**Rules** (the interpretation that eq. 16 counts; ``tests/test_traffic.py`` checks eq. 16
against the empirical frequencies of this decomposition on long random strings):

- **MPF** (looking ahead): a CAV forms a mixed platoon with the HDVs immediately ahead of it,
  at most ``M - 1`` of them (the ``M - 1`` nearest when there are more). A CAV whose
  predecessor is a CAV has no HDV to grab and is an independent CAV (CACC). A CAV directly
  behind the head vehicle (vehicle 1) has no HDV ahead either: independent.
- **MSL** (looking behind): a CAV forms a mixed platoon with the HDVs immediately behind it,
  at most ``M - 1`` of them. A CAV whose follower is a CAV, or which is the last vehicle,
  is independent.
- **CACC** (no platoons): every CAV is independent.
- HDVs grabbed by no platoon are independent HDVs.

A platoon thus always has size ``2 <= m <= M``, and the sub-systems partition ``1..N``
into consecutive blocks, so the head-to-tail transfer function of a realisation is the
product of the sub-systems' transfer functions (:func:`string_stability_of`). With
independent Bernoulli(p) placements, the expected number of sub-systems of each kind per
vehicle is exactly eq. 16 (up to end effects of the finite string).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import integer, penetration
from .errors import ParameterError
from .platoon import Topology
from .stability import Strategy, StringStabilityAnalysis, StringStabilityResult, TrafficSetup
from .spectra import SubsystemKey, SubsystemSpectra, describe_unstable, subsystem_models

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes

__all__ = [
    "Role",
    "Decomposition",
    "decompose",
    "random_placement",
    "SubsystemKey",
    "subsystem_models",
    "string_frequency_response",
    "RealisationStability",
    "string_stability_of",
    "MonteCarloStability",
    "monte_carlo_stability",
]


class Role(enum.IntEnum):
    """What a vehicle is in a decomposition.

    Examples
    --------
    >>> [Role(r).name for r in decompose([1, 0, 0, 1, 1, 0], "MPF", 6).roles]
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
    strategy : Strategy
        ``CACC``, ``MPF`` or ``MSL``.
    mps : int
        Maximum platoon size M.
    cav : ndarray of bool, shape (N,)
        The placement.
    roles : ndarray of int8, shape (N,)
        :class:`Role` of every vehicle.
    platoon_cav, platoon_first, platoon_size : ndarray of int, shape (P,)
        Per mixed platoon, front to back: its CAV, its front vehicle and its size ``m``.

    Examples
    --------
    >>> d = decompose([0, 0, 1, 0, 1, 1, 0, 0, 0], "MPF", 3)
    >>> d.strategy, d.mps, d.n_vehicles
    (<Strategy.MPF: 'MPF'>, 3, 9)
    >>> d.roles.tolist()
    [1, 1, 3, 1, 3, 2, 0, 0, 0]
    >>> d.platoon_cav.tolist(), d.platoon_first.tolist(), d.platoon_size.tolist()
    ([3, 5], [1, 4], [3, 2])
    >>> d.counts(), d.roles.flags.writeable
    ({'hdv': 3, 'cav': 1, 2: 1, 3: 1}, False)
    """

    strategy: Strategy
    mps: int
    cav: NDArray[np.bool_] = field(repr=False)
    roles: NDArray[np.int8] = field(repr=False)
    platoon_cav: NDArray[np.int64] = field(repr=False)
    platoon_first: NDArray[np.int64] = field(repr=False)
    platoon_size: NDArray[np.int64] = field(repr=False)

    def __post_init__(self) -> None:
        n = self.cav.shape[0]
        if self.roles.shape != (n,) or not (self.platoon_cav.shape == self.platoon_first.shape
                                            == self.platoon_size.shape):
            raise ParameterError("decomposition arrays have inconsistent shapes; build it with decompose()")
        for name in ("cav", "roles", "platoon_cav", "platoon_first", "platoon_size"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def n_vehicles(self) -> int:
        """N, the vehicles behind the head."""
        return int(self.cav.shape[0])

    @property
    def platoons(self) -> tuple[tuple[int, int, int], ...]:
        """``(cav, first, size)`` of every mixed platoon, front to back."""
        return tuple(zip(self.platoon_cav.tolist(), self.platoon_first.tolist(), self.platoon_size.tolist()))

    def subsystems(self) -> tuple[tuple[int, SubsystemKey], ...]:
        """``(first vehicle, key)`` of every sub-system in string order (front to back).

        Examples
        --------
        >>> decompose([0, 1, 1, 0, 0], "MSL", 3).subsystems()
        ((1, 'hdv'), (2, 'cav'), (3, 3))
        """
        items: list[tuple[int, SubsystemKey]] = [(int(first), int(size)) for first, size
                                                 in zip(self.platoon_first, self.platoon_size)]
        for role, key in ((Role.HDV, "hdv"), (Role.CAV, "cav")):
            items.extend((int(i) + 1, key) for i in np.flatnonzero(self.roles == role))
        return tuple(sorted(items, key=lambda item: item[0]))

    def counts(self) -> dict[SubsystemKey, int]:
        """Number of sub-systems of each kind: ``"hdv"``, ``"cav"`` and every size ``2..M``.

        Examples
        --------
        >>> decompose([0, 0, 1, 1, 0, 0, 0, 1], "MPF", 3).counts()
        {'hdv': 1, 'cav': 1, 2: 0, 3: 2}
        """
        table: dict[SubsystemKey, int] = {"hdv": int(np.count_nonzero(self.roles == Role.HDV)),
                                          "cav": int(np.count_nonzero(self.roles == Role.CAV))}
        sizes = np.bincount(self.platoon_size, minlength=self.mps + 1)
        table.update({m: int(sizes[m]) for m in range(2, self.mps + 1)})
        return table

    def frequencies(self) -> dict[SubsystemKey, float]:
        """:meth:`counts` divided by N: the empirical counterpart of eq. 16."""
        return {key: count / self.n_vehicles for key, count in self.counts().items()}

    def describe(self) -> str:
        """One character per vehicle: ``h`` independent HDV, ``p`` platoon HDV, ``C`` independent CAV, ``P`` platoon CAV.

        Examples
        --------
        >>> decompose([1, 0, 0, 1, 1, 0], "MPF", 6).describe()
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


def decompose(cav: ArrayLike, strategy: Strategy | Topology | str, mps: int) -> Decomposition:
    """Split a CAV placement into sub-systems by the rules of Sec. II-A (see the module docs).

    Parameters
    ----------
    cav : sequence of bool, length N
        ``cav[i]`` tells whether vehicle ``i + 1`` is a CAV (vehicle 0, the head, is not listed).
    strategy : {"MPF", "MSL", "CACC"}
    mps : int
        Maximum platoon size ``M >= 2``.

    Examples
    --------
    >>> d = decompose([0, 0, 1, 0, 1, 1, 0, 0, 0], "MPF", 3)
    >>> d.describe(), d.platoons
    ('ppPpPChhh', ((3, 1, 3), (5, 4, 2)))
    >>> decompose([0, 0, 1, 0, 1, 1, 0, 0, 0], "MSL", 3).describe()
    'hhPpCPpph'
    """
    cav = _placement(cav)
    strategy = Strategy.parse(strategy)
    mps = integer("maximum platoon size M", mps, low=2)
    n = cav.size
    positions = np.flatnonzero(cav) + 1
    roles = np.full(n, Role.HDV, dtype=np.int8)
    empty = np.zeros(0, dtype=np.int64)
    if strategy is Strategy.CACC or positions.size == 0:
        roles[positions - 1] = Role.CAV
        return Decomposition(strategy, mps, cav, roles, empty, empty, empty)
    if strategy is Strategy.MPF:  # HDVs between the previous CAV (or the head, index 0) and this one
        free = positions - np.concatenate(([0], positions[:-1])) - 1
    else:  # HDVs between this CAV and the next one (or the end of the string, index N + 1)
        free = np.concatenate((positions[1:], [n + 1])) - positions - 1
    size = np.minimum(free, mps - 1) + 1
    grouped = size > 1
    platoon_cav = positions[grouped].astype(np.int64)
    platoon_size = size[grouped].astype(np.int64)
    platoon_first = platoon_cav - platoon_size + 1 if strategy is Strategy.MPF else platoon_cav.copy()
    starts = np.repeat(platoon_first, platoon_size)
    offsets = np.arange(starts.size) - np.repeat(np.cumsum(platoon_size) - platoon_size, platoon_size)
    roles[starts + offsets - 1] = Role.PLATOON_HDV
    roles[positions[~grouped] - 1] = Role.CAV
    roles[platoon_cav - 1] = Role.PLATOON_CAV
    return Decomposition(strategy, mps, cav, roles, platoon_cav, platoon_first, platoon_size)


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
    rng = _generator(seed)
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


def _generator(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(integer("seed", seed, low=0))


# -- exact linear analysis of one realisation ------------------------------------------------
def string_frequency_response(decomposition: Decomposition, omega: ArrayLike,
                              setup: TrafficSetup | None = None) -> NDArray[np.complex128]:
    """Head-to-tail ``v~_N / v~_0`` at ``j omega``: the product of the actual sub-systems.

    Examples
    --------
    >>> d = decompose([0, 1, 0, 0, 1], "MSL", 3)
    >>> g = string_frequency_response(d, [0.0, 0.3])
    >>> round(float(abs(g[0])), 12)
    1.0
    """
    setup = TrafficSetup() if setup is None else setup
    models = subsystem_models(setup, decomposition.strategy, decomposition.mps)
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    response = np.ones(omega.size, dtype=complex)
    for key, count in decomposition.counts().items():
        if count:
            response *= models[key].frequency_response(omega) ** count
    return response


@dataclass(frozen=True)
class RealisationStability:
    """Aggregate magnitude of one realisation's string and its verdict (same rule as the mean-field one).

    Attributes
    ----------
    strategy : Strategy
    mps : int
    counts : dict
        Sub-system counts of the realisation.
    omega, magnitude_db : ndarray
        ``20 log10 |prod_k G_k(j w)|`` on the setup's grid.
    peak_db, peak_frequency : float
        Supremum (0 dB at w -> 0 included) and where it sits, refined near the grid maximum.
    low_frequency_coefficient : float
        ``sum_k n_k c_k`` (the sign of the curvature of ``|G|^2`` at w = 0).
    stable : bool
        Every sub-system present is internally stable, ``low_frequency_coefficient <= 0`` and
        ``peak_db <= tolerance_db``.
    unstable_subsystems : dict
        Sub-systems present in the string that are not internally stable, mapped to their
        spectral abscissae; the string is then unstable, and the magnitudes, the peak and the
        coefficient are NaN.

    Examples
    --------
    One CAV in every group of four vehicles, placed so that each strategy forms 25 full
    platoons of size 4: the MSL string is string stable, the MPF string is not (with M = 4,
    MPF needs about 40 % of CAVs, see :func:`~symplatoon.stability.critical_penetration`):

    >>> setup = TrafficSetup()
    >>> msl = string_stability_of(decompose([1, 0, 0, 0] * 25, "MSL", 4), setup)
    >>> msl.counts, msl.stable, msl.peak_db
    ({'hdv': 0, 'cav': 0, 2: 0, 3: 0, 4: 25}, True, 0.0)
    >>> mpf = string_stability_of(decompose([0, 0, 0, 1] * 25, "MPF", 4), setup)
    >>> mpf.counts, mpf.stable, round(mpf.peak_db, 3), round(mpf.peak_frequency, 3)
    ({'hdv': 0, 'cav': 0, 2: 0, 3: 0, 4: 25}, False, 0.262, 0.154)

    With an HDV law that is itself unstable, a string holding one independent HDV is
    unstable, and one in which every HDV rides in an MSL platoon is judged on its magnitudes:

    >>> from symplatoon.models import S, V, CarFollowingModel
    >>> repelled = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
    >>> one_free = string_stability_of(decompose([0, 1, 0, 0, 0], "MSL", 4), repelled)
    >>> one_free.stable, one_free.reason
    (False, 'the independent HDV is not internally stable (spectral abscissa +1.45)')
    >>> string_stability_of(decompose([1, 0, 0, 0], "MSL", 4), repelled).unstable_subsystems
    {}
    """

    strategy: Strategy
    mps: int
    counts: dict[SubsystemKey, int]
    omega: NDArray[np.float64] = field(repr=False)
    magnitude_db: NDArray[np.float64] = field(repr=False)
    peak_db: float
    peak_frequency: float
    low_frequency_coefficient: float
    stable: bool
    tolerance_db: float
    unstable_subsystems: dict[SubsystemKey, float] = field(default_factory=dict)

    @property
    def reason(self) -> str:
        """Which sub-systems are not internally stable (empty when all are)."""
        return describe_unstable(self.unstable_subsystems, self.strategy)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready scalars (NaN figures become None)."""
        def finite(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {"strategy": self.strategy.value, "mps": self.mps, "counts": {str(k): v for k, v in self.counts.items()},
                "peak_db": finite(self.peak_db), "peak_frequency": finite(self.peak_frequency), "stable": self.stable,
                "low_frequency_coefficient": finite(self.low_frequency_coefficient),
                "tolerance_db": self.tolerance_db,
                "unstable_subsystems": {str(k): a for k, a in self.unstable_subsystems.items()}, "reason": self.reason}


def string_stability_of(decomposition: Decomposition, setup: TrafficSetup | None = None) -> RealisationStability:
    """Exact linear string stability of one realisation (product of its sub-systems, not eq. 15).

    Examples
    --------
    >>> cav = random_placement(100, 0.3, seed=0)
    >>> result = string_stability_of(decompose(cav, "MSL", 6))
    >>> result.peak_db >= 0.0
    True
    """
    setup = TrafficSetup() if setup is None else setup
    spectra = SubsystemSpectra(setup, decomposition.strategy, decomposition.mps)
    ev = spectra.evaluate(spectra.weight_matrix([decomposition.counts()]))
    return RealisationStability(decomposition.strategy, decomposition.mps, decomposition.counts(), spectra.omega,
                                ev.magnitude_db[0], float(ev.peak_db[0]), float(ev.peak_frequency[0]),
                                float(ev.low_frequency_coefficient[0]), bool(ev.stable[0]), setup.tolerance_db,
                                ev.unstable_subsystems[0])


@dataclass(frozen=True)
class MonteCarloStability:
    """Distribution over random placements of the exact peak, next to the mean-field (eq. 15-16) verdict.

    Attributes
    ----------
    peaks_db : ndarray, shape (R,)
        Peak of every realisation's aggregate magnitude.
    peak_frequencies : ndarray, shape (R,)
    stable : ndarray of bool, shape (R,)
        Every realisation's verdict.
    mean_field : StringStabilityResult
        The mean-field criterion at the same ``p``, ``M`` and ``N``.

    Examples
    --------
    Just above the mean-field critical rate of MSL with M = 4 (about 0.225), a fifth of the
    placements of 1000 vehicles are still string unstable:

    >>> mc = monte_carlo_stability("MSL", 4, 0.23, placements=40, seed=0)
    >>> mc.n_vehicles, mc.peaks_db.shape, mc.mean_field.stable, mc.stable_fraction
    (1000, (40,), True, 0.8)
    >>> round(mc.to_dict()["peak_db_q95"], 3)
    0.036
    """

    strategy: Strategy
    mps: int
    p: float
    n_vehicles: int
    peaks_db: NDArray[np.float64] = field(repr=False)
    peak_frequencies: NDArray[np.float64] = field(repr=False)
    stable: NDArray[np.bool_] = field(repr=False)
    mean_field: StringStabilityResult = field(repr=False)

    @property
    def stable_fraction(self) -> float:
        """Share of the realisations that are string stable."""
        return float(np.mean(self.stable))

    def to_dict(self) -> dict[str, Any]:
        """Summary statistics (JSON-ready)."""
        q = np.quantile(self.peaks_db, [0.05, 0.5, 0.95])
        return {"strategy": self.strategy.value, "mps": self.mps, "p": self.p, "n_vehicles": self.n_vehicles,
                "placements": int(self.peaks_db.size), "stable_fraction": self.stable_fraction,
                "peak_db_mean": float(self.peaks_db.mean()), "peak_db_q05": float(q[0]),
                "peak_db_median": float(q[1]), "peak_db_q95": float(q[2]),
                "mean_field_peak_db": self.mean_field.peak_db, "mean_field_stable": self.mean_field.stable}

    def plot(self, ax: matplotlib.axes.Axes | None = None) -> matplotlib.axes.Axes:
        """Histogram of the peaks with the mean-field peak marked."""
        import matplotlib.pyplot as plt

        ax = plt.subplots()[1] if ax is None else ax
        ax.hist(self.peaks_db, bins=30, color="0.6")
        ax.axvline(self.mean_field.peak_db, color="C3", label="mean field (eq. 15-16)")
        ax.set(xlabel="peak of the head-to-tail magnitude (dB)", ylabel="placements",
               title=f"{self.strategy.value}, M = {self.mps}, p = {self.p:g}, N = {self.n_vehicles}")
        ax.legend()
        return ax


def monte_carlo_stability(strategy: Strategy | str, mps: int, p: float, *, placements: int,
                          seed: int | np.random.Generator, setup: TrafficSetup | None = None,
                          method: Literal["count", "bernoulli"] = "count") -> MonteCarloStability:
    """Exact peaks of ``placements`` random realisations of ``N = setup.n_vehicles`` vehicles.

    Examples
    --------
    >>> mc = monte_carlo_stability("MSL", 6, 0.2, placements=50, seed=0)
    >>> mc.peaks_db.shape, mc.mean_field.stable
    ((50,), True)
    """
    setup = TrafficSetup() if setup is None else setup
    strategy = Strategy.parse(strategy)
    cav = random_placement(setup.n_vehicles, p, seed=seed, n_runs=placements, method=method)
    spectra = SubsystemSpectra(setup, strategy, mps)
    ev = spectra.evaluate(spectra.weight_matrix([decompose(row, strategy, mps).counts() for row in cav]))
    mean_field = StringStabilityAnalysis(strategy, mps, setup).at(p, mps)
    return MonteCarloStability(strategy, integer("maximum platoon size M", mps, low=2), penetration(p),
                               setup.n_vehicles, ev.peak_db, ev.peak_frequency, ev.stable, mean_field)
