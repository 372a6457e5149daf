"""String stability of a mixed traffic flow (paper eq. 15-16).

The flow of ``N`` vehicles behind the head vehicle is a cascade of sub-systems:
independent HDVs (``G_HDV``), independent CAVs (``G_CAV``, CACC) and mixed platoons
of size ``m = 2..M`` (``G_m``, one CAV with LQR or any other design). In the
mean-field mixture of eq. 15 each sub-system appears ``N p_k`` times, so

    20 log10 |G_flow(jw)| = N * sum_k p_k * 20 log10 |G_k(jw)|.

**Verdict.** Every sub-system has DC gain 1, so the aggregate tends to 0 dB as
``w -> 0``. The flow is declared string stable when

0. every sub-system of positive weight is internally stable: the closed-loop ``A`` of the
   independent HDV, the independent CAV and each platoon has a strictly negative spectral
   abscissa (no margin). A flow that weighs an unstable one is unstable, whatever its
   magnitudes; the result names it (``unstable_subsystems``, ``reason``) and carries NaN
   for the peak and the coefficient. A design that cannot stabilize a platoon raises
   :class:`~symplatoon.errors.AnalysisError` naming the platoon;
1. the analytic low-frequency coefficient ``sum_k p_k c_k`` (``|G_k(jw)|^2 = 1 + c_k w^2 + ...``)
   is ``<= 0``, i.e. the magnitude leaves 0 dB downwards, and
2. the peak of the aggregate magnitude over a logarithmic grid from ``omega_min``
   (default 1e-4 rad/s) to ``omega_max``, refined around its maximum, is at most
   ``tolerance_db`` (default 1e-6 dB, which only absorbs rounding: the sum is
   multiplied by N = 1000).

The reported peak includes the ``w -> 0`` limit (0 dB at frequency 0).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ._validation import integer, max_platoon_size, penetration, real
from .design import Design, LQRDesign, PrecomputedDesign
from synthesis.errors import SynthesisError

from .errors import AnalysisError, ParameterError
from .models.base import CarFollowingModel, Linearization
from .models.cacc import cacc
from .models.ovm import ovm
from .platoon import PlatoonPlant, Topology, assemble
from .spectra import SubsystemKey, SubsystemSpectra, describe_unstable
from .transfer import StateSpaceResponse, car_following_state_space, closed_loop

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes

__all__ = [
    "Strategy",
    "TrafficSetup",
    "MixtureWeights",
    "mixture_weights",
    "StringStabilityAnalysis",
    "StringStabilityResult",
    "CriticalPenetration",
    "string_stability",
    "critical_penetration",
]

#: The paper reads critical rates on this grid (10 % steps, 0 and 100 % included).
PAPER_GRID: tuple[float, ...] = tuple(round(0.1 * k, 10) for k in range(11))


class Strategy(str, enum.Enum):
    """How the CAVs of the flow are controlled.

    Examples
    --------
    >>> [s.value for s in Strategy]
    ['CACC', 'MPF', 'MSL']
    >>> Strategy.CACC.topology is None, Strategy.MSL.topology
    (True, <Topology.MSL: 'MSL'>)
    """

    CACC = "CACC"  #: every CAV runs CACC (eq. 22); no platoons
    MPF = "MPF"  #: mixed platoons, CAV at the tail looking ahead
    MSL = "MSL"  #: mixed platoons, CAV at the head looking behind

    @classmethod
    def parse(cls, value: object) -> Strategy:
        """Accept a :class:`Strategy`, a :class:`~symplatoon.platoon.Topology` or a name in any case.

        Examples
        --------
        >>> Strategy.parse("mpf")
        <Strategy.MPF: 'MPF'>
        """
        if isinstance(value, Strategy):
            return value
        if isinstance(value, Topology):
            return cls(value.value)
        try:
            return cls(str(value).upper())
        except ValueError:
            raise ParameterError(f"topology must be one of {[s.value for s in cls]}; got {value!r}") from None

    @property
    def topology(self) -> Topology | None:
        """The platoon topology, or None for pure CACC."""
        return None if self is Strategy.CACC else Topology(self.value)


@dataclass(frozen=True)
class MixtureWeights:
    """Per-vehicle probabilities of each sub-system (eq. 16).

    ``platoons[m]`` is the probability that a given vehicle position ends a mixed platoon of
    size ``m``; a platoon holds ``m`` vehicles, so :attr:`expected_vehicles` is 1.

    Examples
    --------
    >>> w = mixture_weights(0.3, 4)
    >>> round(w.expected_vehicles, 12)
    1.0
    """

    p: float
    mps: int
    hdv: float
    cav: float
    platoons: dict[int, float] = field(default_factory=dict)

    @property
    def expected_vehicles(self) -> float:
        """``p_HDV + p_CAV + sum_m m p_m``: vehicles covered per position (1 when consistent)."""
        return self.hdv + self.cav + sum(m * w for m, w in self.platoons.items())

    @property
    def expected_cavs(self) -> float:
        """CAVs per position (equals ``p``)."""
        return self.cav + sum(self.platoons.values())


def mixture_weights(p: float, mps: int, strategy: Strategy | str = Strategy.MPF) -> MixtureWeights:
    """Sub-system probabilities for penetration ``p`` and maximum platoon size ``mps`` (eq. 16).

    MPF and MSL share the same weights: ``p_M = p (1-p)^(M-1)``,
    ``p_m = p^2 (1-p)^(m-1)`` for ``2 <= m < M``, ``p_CAV = p^2``, ``p_HDV = (1-p)^M``.
    Pure CACC has ``p_CAV = p`` and ``p_HDV = 1 - p``.

    Examples
    --------
    >>> w = mixture_weights(0.5, 3)
    >>> w.hdv, w.cav, w.platoons
    (0.125, 0.25, {2: 0.125, 3: 0.125})
    """
    p = penetration(p)
    mps = integer("maximum platoon size M", mps, low=2)
    if Strategy.parse(strategy) is Strategy.CACC:
        return MixtureWeights(p=p, mps=mps, hdv=1.0 - p, cav=p)
    q = 1.0 - p
    platoons = {m: p * p * q ** (m - 1) for m in range(2, mps)}
    platoons[mps] = p * q ** (mps - 1)
    return MixtureWeights(p=p, mps=mps, hdv=q**mps, cav=p * p, platoons=platoons)


def _default_hdv() -> CarFollowingModel:
    return ovm()


def _default_cav() -> CarFollowingModel:
    return cacc()


@dataclass(frozen=True, eq=False)
class TrafficSetup:
    """Everything the linear analysis depends on (defaults: the paper's Table I, v* = 15 m/s).

    Parameters
    ----------
    hdv : CarFollowingModel
        Model of every HDV (independent or inside a platoon); also the MSL CAV's base law.
    cav : CarFollowingModel
        Model of the independent CAVs (CACC).
    v_eq : float
        Equilibrium velocity v*, m/s.
    n_vehicles : int
        N, the number of vehicles behind the head vehicle.
    design : Design
        Callable giving the platoon CAV's gain; :class:`~symplatoon.design.LQRDesign` by default.
    tolerance_db : float
        Allowed peak above 0 dB for the verdict.
    omega_min, omega_max : float
        Frequency grid bounds, rad/s.
    n_omega : int
        Number of logarithmically spaced grid frequencies.

    Examples
    --------
    >>> setup = TrafficSetup()
    >>> round(setup.hdv_linearization.alpha2, 12), setup.n_vehicles
    (1.5, 1000)
    """

    hdv: CarFollowingModel = field(default_factory=_default_hdv)
    cav: CarFollowingModel = field(default_factory=_default_cav)
    v_eq: float = 15.0
    n_vehicles: int = 1000
    design: Design = field(default_factory=LQRDesign)
    tolerance_db: float = 1e-6
    omega_min: float = 1e-4
    omega_max: float = 100.0
    n_omega: int = 2000

    def __post_init__(self) -> None:
        for name in ("hdv", "cav"):
            if not isinstance(getattr(self, name), CarFollowingModel):
                raise ParameterError(f"{name} must be a CarFollowingModel; got {type(getattr(self, name)).__name__}")
        if not callable(self.design):
            raise ParameterError(f"design must be callable plant -> K; got {self.design!r}")
        object.__setattr__(self, "v_eq", real("v_eq", self.v_eq, low=0.0, low_open=True))
        object.__setattr__(self, "n_vehicles", integer("n_vehicles", self.n_vehicles, low=1))
        object.__setattr__(self, "tolerance_db", real("tolerance_db", self.tolerance_db, low=0.0))
        low = real("omega_min", self.omega_min, low=0.0, low_open=True)
        high = real("omega_max", self.omega_max, low=low, low_open=True)
        object.__setattr__(self, "omega_min", low)
        object.__setattr__(self, "omega_max", high)
        object.__setattr__(self, "n_omega", integer("n_omega", self.n_omega, low=16))

    @cached_property
    def hdv_linearization(self) -> Linearization:
        """alpha1..alpha3 of the HDV model at v*."""
        return self.hdv.linearize(self.v_eq)

    @cached_property
    def cav_linearization(self) -> Linearization:
        """alpha1..alpha3 of the independent-CAV model at v*."""
        return self.cav.linearize(self.v_eq)

    @property
    def omega(self) -> NDArray[np.float64]:
        """The logarithmic frequency grid, rad/s."""
        return np.logspace(math.log10(self.omega_min), math.log10(self.omega_max), self.n_omega)

    def plant(self, topology: Topology | str, m: int) -> PlatoonPlant:
        """The open-loop platoon of size ``m``."""
        return assemble(topology, m, self.hdv_linearization)

    def gain(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        """The design's gain for ``plant``, checked for shape and closed-loop stability.

        Raises
        ------
        AnalysisError
            One line naming the platoon, when the design fails (e.g. an MPF platoon of HDVs
            that are not internally stable is not stabilizable: its CAV cannot reach the HDV
            modes ahead of it) or returns a gain that leaves ``A - B K`` unstable.

        Examples
        --------
        >>> from symplatoon.models import S, V, CarFollowingModel
        >>> setup = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
        >>> setup.gain(setup.plant("MPF", 2))
        Traceback (most recent call last):
        ...
        symplatoon.errors.AnalysisError: LQRDesign failed for the MPF platoon of size 2: (A, B) is not stabilizable: unstable modes [(1.450833+0j)] are unreachable from B (the repelled HDVs are not internally stable at v* = 15 m/s: spectral abscissa +1.45)
        """
        where = f"the {plant.topology.value} platoon of size {plant.m}"
        try:
            K = np.asarray(self.design(plant), dtype=float)
        except (SynthesisError, np.linalg.LinAlgError) as exc:
            raise AnalysisError(f"{_design_name(self.design)} failed for {where}: {exc}{self._hdv_note()}") from exc
        if K.size != plant.n_states or not np.all(np.isfinite(K)):
            raise AnalysisError(f"design returned an invalid gain of shape {K.shape} for {where}")
        try:
            closed_loop(plant, K)
        except AnalysisError as exc:
            raise AnalysisError(f"{_design_name(self.design)} does not stabilize {where}: "
                                f"{str(exc).partition(': ')[2]}{self._hdv_note()}") from None
        return K.reshape(1, -1)

    def _hdv_note(self) -> str:
        """`` (the X HDVs are not internally stable ...)`` when they are not, else empty."""
        abscissa = car_following_state_space(self.hdv_linearization).spectral_abscissa
        if abscissa < 0.0:
            return ""
        return (f" (the {self.hdv.name} HDVs are not internally stable at v* = {self.v_eq:g} m/s: "
                f"spectral abscissa {abscissa:+.3g})")

    def precomputed(self, topologies: Iterable[Topology | str], mps: int) -> TrafficSetup:
        """This setup with its design run once for every platoon ``m = 2..mps`` of ``topologies``.

        Returns a copy whose design is a :class:`~symplatoon.design.PrecomputedDesign`: the
        analysis and the simulator then look the gains up instead of solving again (worth it
        for the LMI and non-smooth designs, which take 0.1-10 s per platoon).

        Examples
        --------
        >>> from symplatoon.design import HinfDesign
        >>> setup = TrafficSetup(design=HinfDesign()).precomputed(["MPF", "MSL"], 4)
        >>> len(setup.design.plants), setup.design.seconds > 0
        (6, True)
        >>> bool((setup.gain(setup.plant("MSL", 4)) == setup.design.gains[-1]).all())
        True
        """
        mps = integer("mps", mps, low=2)
        plants = [self.plant(topology, m) for topology in topologies for m in range(2, mps + 1)]
        return dataclasses.replace(self, design=PrecomputedDesign.of(self.gain, plants))

    def closed_loop(self, topology: Topology | str, m: int) -> StateSpaceResponse:
        """``G_m`` as a closed-loop state space under the setup's design."""
        plant = self.plant(topology, m)
        return closed_loop(plant, self.gain(plant))


def _design_name(design: Design) -> str:
    """The class name of a design object, ``design f`` for a function ``f``, ``the design`` for a lambda."""
    name = getattr(design, "__name__", None)
    if isinstance(name, str):
        return f"design {name}" if name.isidentifier() else "the design"
    return type(design).__name__


def _finite_or_none(value: float | None) -> float | None:
    """JSON has no NaN: the peaks of a flow with an internally unstable sub-system become None."""
    return None if value is None or not math.isfinite(value) else value


@dataclass(frozen=True)
class StringStabilityResult:
    """Aggregate frequency response of one mixed flow and its verdict.

    Attributes
    ----------
    strategy : Strategy
    mps : int
        Maximum platoon size M.
    p : float
        Penetration rate.
    omega : ndarray
        Frequencies of :attr:`magnitude_db`, rad/s (the grid plus the refinement points).
    magnitude_db : ndarray
        ``20 log10 |G_flow(jw)|``.
    peak_db, peak_frequency : float
        Supremum of the magnitude (including the 0 dB limit at w -> 0) and where it sits.
        NaN (like the magnitudes) when :attr:`unstable_subsystems` is not empty.
    low_frequency_coefficient : float
        ``N sum_k p_k c_k`` (the curvature of ``|G_flow(jw)|^2`` at w = 0 is this times
        ``ln 10 / 10`` in dB); positive means unstable however small the bump. NaN when
        :attr:`unstable_subsystems` is not empty.
    stable : bool
        The verdict (see module docs).
    tolerance_db : float
    weights : MixtureWeights
    unstable_subsystems : dict
        Sub-systems of positive weight that are not internally stable (``"hdv"``, ``"cav"`` or
        a platoon size), mapped to their spectral abscissae; the flow is then unstable.

    Examples
    --------
    MSL with M = 4 is string unstable at 20 % penetration and stable at 30 %:

    >>> analysis = StringStabilityAnalysis("MSL", 4)
    >>> result = analysis.at(0.2)
    >>> result.stable, round(result.peak_db, 3), round(result.peak_frequency, 2)
    (False, 1.612, 0.14)
    >>> result.low_frequency_coefficient > 0  # the magnitude leaves 0 dB upwards
    True
    >>> result.omega.shape == result.magnitude_db.shape, round(result.weights.hdv, 4)
    (True, 0.4096)
    >>> analysis.at(0.3).stable, analysis.at(0.3).peak_db
    (True, 0.0)

    An HDV law that is itself unstable (``dF/ds < 0``: a real pole at +1.45) makes every flow
    holding independent HDVs unstable, whatever the magnitudes would say:

    >>> from symplatoon.models import S, V, CarFollowingModel
    >>> setup = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
    >>> result = string_stability("MSL", 4, 0.0, setup)
    >>> result.stable, result.unstable_subsystems.keys(), result.peak_db
    (False, dict_keys(['hdv']), nan)
    >>> result.reason
    'the independent HDV is not internally stable (spectral abscissa +1.45)'
    """

    strategy: Strategy
    mps: int
    p: float
    omega: NDArray[np.float64] = field(repr=False)
    magnitude_db: NDArray[np.float64] = field(repr=False)
    peak_db: float
    peak_frequency: float
    low_frequency_coefficient: float
    stable: bool
    tolerance_db: float
    weights: MixtureWeights = field(repr=False)
    unstable_subsystems: dict[SubsystemKey, float] = field(default_factory=dict)

    @property
    def reason(self) -> str:
        """Which sub-systems are not internally stable (empty when all are)."""
        return describe_unstable(self.unstable_subsystems, self.strategy)

    def to_dict(self) -> dict[str, Any]:
        """Scalars only, JSON-ready (NaN figures become None)."""
        return {"strategy": self.strategy.value, "mps": self.mps, "p": self.p,
                "peak_db": _finite_or_none(self.peak_db), "peak_frequency": _finite_or_none(self.peak_frequency),
                "stable": self.stable, "low_frequency_coefficient": _finite_or_none(self.low_frequency_coefficient),
                "tolerance_db": self.tolerance_db,
                "unstable_subsystems": {str(k): a for k, a in self.unstable_subsystems.items()},
                "reason": self.reason}

    def plot(self, ax: matplotlib.axes.Axes | None = None, **kwargs: Any) -> matplotlib.axes.Axes:
        """Magnitude versus frequency on a log axis, stable region shaded.

        Raises :class:`~symplatoon.errors.AnalysisError` when :attr:`unstable_subsystems` is not
        empty: such a flow has no magnitude curve to show.
        """
        from .plotting import plot_magnitude

        if self.unstable_subsystems:
            raise AnalysisError(f"no magnitude to plot for {self.strategy.value}, M = {self.mps}, "
                                f"p = {self.p:g}: {self.reason}")

        return plot_magnitude(self, ax=ax, **kwargs)


@dataclass(frozen=True)
class CriticalPenetration:
    """Smallest penetration rate that makes the flow string stable.

    Attributes
    ----------
    critical : float or None
        Strict value: bisection to ``resolution``; None when no ``p <= 1`` works.
    grid_critical : float or None
        First stable value on ``grid`` (the paper reads a 10 % grid).
    peak_db_at_critical : float or None
        Peak of the aggregate magnitude at ``critical``.
    monotone : bool
        Whether the verdicts on the coarse scan switch from unstable to stable only once.
    reason : str
        Why ``critical`` is None, or what was noticed (non-monotone verdicts, sub-systems that
        are not internally stable at some scanned rates).
    unstable_subsystems : dict
        Sub-systems found not internally stable at some scanned rate (key -> spectral abscissa).

    Examples
    --------
    >>> result = critical_penetration("MSL", 4)
    >>> round(result.critical, 3), result.grid_critical, result.monotone, result.reason
    (0.225, 0.3, True, '')
    >>> result.peak_db_at_critical, result.to_dict()["critical_penetration"] == result.critical
    (0.0, True)

    With HDVs that are not internally stable, only a flow without independent HDVs can be
    stable; under MSL that is p = 1 (every vehicle a CAV), and the reason says why:

    >>> from symplatoon.models import S, V, CarFollowingModel
    >>> setup = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
    >>> result = critical_penetration("MSL", 4, setup)
    >>> result.critical, result.unstable_subsystems.keys()
    (1.0, dict_keys(['hdv']))
    >>> result.reason
    'unstable below the critical rate: the independent HDV is not internally stable (spectral abscissa +1.45)'
    """

    strategy: Strategy
    mps: int
    critical: float | None
    grid_critical: float | None
    grid: tuple[float, ...]
    peak_db_at_critical: float | None
    monotone: bool
    resolution: float
    reason: str = ""
    unstable_subsystems: dict[SubsystemKey, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {"topology": self.strategy.value, "mps": self.mps, "critical_penetration": self.critical,
                "grid_critical_penetration": self.grid_critical, "peak_db_at_critical": self.peak_db_at_critical,
                "monotone": self.monotone, "resolution": self.resolution, "grid": list(self.grid),
                "reason": self.reason,
                "unstable_subsystems": {str(k): a for k, a in self.unstable_subsystems.items()}}


class StringStabilityAnalysis:
    """Sub-system spectra of one strategy, computed once and reused for every ``p`` and ``M``.

    Parameters
    ----------
    strategy : Strategy or str
        ``"CACC"``, ``"MPF"`` or ``"MSL"``.
    max_mps : int
        Largest maximum platoon size that will be asked for (platoons ``2..max_mps`` are designed).
    setup : TrafficSetup

    Examples
    --------
    >>> analysis = StringStabilityAnalysis("MSL", 4)
    >>> analysis.at(0.3, 4).stable, analysis.at(0.2, 4).stable
    (True, False)
    """

    def __init__(self, strategy: Strategy | str, max_mps: int, setup: TrafficSetup | None = None) -> None:
        self.strategy = Strategy.parse(strategy)
        self.max_mps = max_platoon_size(max_mps)
        self.setup = setup if setup is not None else TrafficSetup()
        if not isinstance(self.setup, TrafficSetup):
            raise ParameterError(f"setup must be a TrafficSetup; got {type(self.setup).__name__}")
        self.spectra = SubsystemSpectra(self.setup, self.strategy, self.max_mps)
        self.omega = self.spectra.omega

    def _table(self, weights: MixtureWeights) -> dict[SubsystemKey, float]:
        """Eq. 15's exponents ``N p_k`` by sub-system kind."""
        n = self.setup.n_vehicles
        table: dict[SubsystemKey, float] = {"hdv": n * weights.hdv, "cav": n * weights.cav}
        table.update({m: n * w for m, w in weights.platoons.items()})
        return table

    def weights(self, p: float, mps: int | None = None) -> MixtureWeights:
        """Eq. 16 for this strategy."""
        mps = self.max_mps if mps is None else integer("maximum platoon size M", mps, low=2)
        if mps > self.max_mps and self.strategy is not Strategy.CACC:
            raise ParameterError(f"M must be <= {self.max_mps} for this analysis; got {mps}")
        return mixture_weights(p, mps, self.strategy)

    def at(self, p: float, mps: int | None = None, refine: bool = True) -> StringStabilityResult:
        """Aggregate magnitude, peak and verdict at penetration ``p`` and maximum platoon size ``mps``."""
        weights = self.weights(p, mps)
        ev = self.spectra.evaluate(self.spectra.weight_matrix([self._table(weights)]), refine=refine)
        omega, magnitude = self.omega, ev.magnitude_db[0]
        extra = ~np.isnan(ev.local_omega[0])
        if extra.any():
            omega = np.concatenate([omega, ev.local_omega[0, extra]])
            magnitude = np.concatenate([magnitude, ev.local_db[0, extra]])
            order = np.argsort(omega, kind="stable")
            omega, magnitude = omega[order], magnitude[order]
        return StringStabilityResult(
            strategy=self.strategy, mps=weights.mps, p=weights.p, omega=omega, magnitude_db=magnitude,
            peak_db=float(ev.peak_db[0]), peak_frequency=float(ev.peak_frequency[0]),
            low_frequency_coefficient=float(ev.low_frequency_coefficient[0]), stable=bool(ev.stable[0]),
            tolerance_db=self.setup.tolerance_db, weights=weights, unstable_subsystems=ev.unstable_subsystems[0])

    def is_stable(self, p: float, mps: int | None = None) -> bool:
        """The verdict alone."""
        return self.at(p, mps).stable

    def critical_penetration(self, mps: int | None = None, grid: Sequence[float] = PAPER_GRID,
                             resolution: float = 1e-4, scan: int = 101) -> CriticalPenetration:
        """Smallest ``p`` in [0, 1] with a string-stable flow (bisection to ``resolution``).

        The verdict is first scanned on ``scan`` equally spaced rates; bisection then runs
        between the last unstable and the first stable one. ``monotone`` tells whether the
        scan switched only once.

        Examples
        --------
        >>> StringStabilityAnalysis("MPF", 4).critical_penetration(4).grid_critical
        0.4
        """
        mps = self.max_mps if mps is None else mps
        resolution = real("resolution", resolution, low=0.0, low_open=True, high=0.5)
        grid = tuple(sorted(penetration(g, "grid value") for g in grid))
        scan_p = np.linspace(0.0, 1.0, integer("scan", scan, low=3))
        scanned = [self.at(p, mps) for p in scan_p]
        verdicts = np.array([result.stable for result in scanned])
        unstable = {k: a for result in scanned for k, a in result.unstable_subsystems.items()}
        switches = int(np.count_nonzero(verdicts[1:] != verdicts[:-1]))
        monotone = switches <= 1 and (switches == 0 or not verdicts[0])
        grid_critical = next((g for g in grid if self.is_stable(g, mps)), None)
        notes = [] if monotone else [
            f"verdict is not monotone in p ({switches} switches on a {scan}-point scan); "
            "critical is the first stable rate"]
        internal = describe_unstable(unstable, self.strategy)
        if not verdicts.any():
            reason = f"not string stable for any p in [0, 1] (scan of {scan} rates)" + (f": {internal}" if internal else "")
            return CriticalPenetration(self.strategy, mps, None, grid_critical, grid, None, monotone, resolution,
                                       reason=reason, unstable_subsystems=unstable)
        if internal:
            notes.insert(0, f"unstable below the critical rate: {internal}")
        first = int(np.argmax(verdicts))
        if first == 0:
            critical = 0.0
        else:
            low, high = float(scan_p[first - 1]), float(scan_p[first])
            while high - low > resolution:
                mid = 0.5 * (low + high)
                if self.is_stable(mid, mps):
                    high = mid
                else:
                    low = mid
            critical = round(high, 10)
        return CriticalPenetration(self.strategy, mps, critical, grid_critical, grid,
                                   self.at(critical, mps).peak_db, monotone, resolution, "; ".join(notes), unstable)


def string_stability(strategy: Strategy | str, mps: int, p: float,
                     setup: TrafficSetup | None = None) -> StringStabilityResult:
    """One-shot :meth:`StringStabilityAnalysis.at`.

    Examples
    --------
    >>> result = string_stability("MSL", 6, 0.2)
    >>> result.stable, result.peak_frequency
    (True, 0.0)
    """
    return StringStabilityAnalysis(strategy, mps, setup).at(p, mps)


def critical_penetration(strategy: Strategy | str, mps: int, setup: TrafficSetup | None = None,
                         grid: Sequence[float] = PAPER_GRID, resolution: float = 1e-4) -> CriticalPenetration:
    """One-shot :meth:`StringStabilityAnalysis.critical_penetration`.

    Examples
    --------
    >>> critical_penetration("CACC", 4).grid_critical
    0.5
    """
    return StringStabilityAnalysis(strategy, mps, setup).critical_penetration(mps, grid, resolution)
