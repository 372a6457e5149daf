"""String stability of a mixed traffic flow (paper eq. 15-16).

The flow of ``N`` vehicles behind the head vehicle is a cascade of sub-systems:
independent HDVs (``G_HDV``), independent CAVs (``G_CAV``, CACC) and mixed platoons
of size ``m = 2..M`` (``G_m``, one CAV with LQR or any other design). In the
mean-field mixture of eq. 15 each sub-system appears ``N p_k`` times, so::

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

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._validation import integer, json_number, penetration, real
from ..errors import AnalysisError, ParameterError
from ..linear.frequency import FrequencyGrid, from_db
from ..setup import TrafficSetup
from ..traffic.topology import MixtureWeights, Topology
from .spectra import PAPER_GRID, SubsystemKey, SubsystemSpectra, describe_unstable

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes

__all__ = [
    "PAPER_GRID",
    "StringStabilityAnalysis",
    "StringStabilityResult",
    "CriticalPenetration",
    "string_stability",
    "critical_penetration",
]


@dataclass(frozen=True)
class StringStabilityResult:
    """Aggregate frequency response of one mixed flow and its verdict.

    Attributes
    ----------
    topology : Topology
    p : float
        Penetration rate.
    omega : ndarray
        Frequencies of :attr:`magnitude_db`, rad/s (the grid plus the refinement points).
    magnitude_db : ndarray
        ``20 log10 |G_flow(jw)|``.
    peak_db, peak_frequency : float
        Supremum of the magnitude in dB (including the 0 dB limit at w -> 0) and where it sits;
        :attr:`peak_magnitude` is the same as ``sup |G_flow|``. NaN (like the magnitudes) when
        :attr:`unstable_subsystems` is not empty.
    low_frequency_coefficient : float
        ``N sum_k p_k c_k`` (the curvature of ``|G_flow(jw)|^2`` at w = 0 is this times
        ``ln 10 / 10`` in dB); positive means unstable however small the bump. NaN when
        :attr:`unstable_subsystems` is not empty.
    string_stable : bool
        The verdict (see module docs): magnitude bounded and every sub-system internally stable.
    tolerance_db : float
    weights : MixtureWeights
    unstable_subsystems : dict
        Sub-systems of positive weight that are not internally stable (``"hdv"``, ``"cav"`` or
        a :class:`~symplatoon.traffic.topology.Platoon`), mapped to their spectral abscissae; the flow is then unstable.

    Examples
    --------
    MSL with M = 4 is string unstable at 20 % penetration and stable at 30 %:

    >>> analysis = StringStabilityAnalysis(Topology.msl(4))
    >>> result = analysis.at(0.2)
    >>> result.string_stable, round(result.peak_db, 3), round(result.peak_frequency, 2)
    (False, 1.612, 0.14)
    >>> round(result.peak_magnitude, 4)  # 10^(peak_db / 20)
    1.2039
    >>> result.low_frequency_coefficient > 0  # the magnitude leaves 0 dB upwards
    True
    >>> result.omega.shape == result.magnitude_db.shape, round(result.weights.hdv, 4)
    (True, 0.4096)
    >>> analysis.at(0.3).string_stable, analysis.at(0.3).peak_db
    (True, 0.0)

    An HDV law that is itself unstable (``dF/ds < 0``: a real pole at +1.45) makes every flow
    holding independent HDVs unstable, whatever the magnitudes would say:

    >>> from symplatoon.models import S, V, CarFollowingModel
    >>> setup = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
    >>> result = string_stability(Topology.msl(4), 0.0, setup)
    >>> result.string_stable, result.unstable_subsystems.keys(), result.peak_db
    (False, dict_keys(['hdv']), nan)
    >>> result.reason
    'the independent HDV is not internally stable (spectral abscissa +1.45)'
    """

    topology: Topology
    p: float
    omega: NDArray[np.float64] = field(repr=False)
    magnitude_db: NDArray[np.float64] = field(repr=False)
    peak_db: float
    peak_frequency: float
    low_frequency_coefficient: float
    string_stable: bool
    tolerance_db: float
    weights: MixtureWeights = field(repr=False)
    unstable_subsystems: dict[SubsystemKey, float] = field(default_factory=dict)

    @property
    def mps(self) -> int:
        """The topology's maximum platoon size."""
        return self.topology.mps

    @property
    def peak_magnitude(self) -> float:
        """:attr:`peak_db` as a magnitude, ``sup |G_flow(jw)| = 10^(peak_db / 20)`` (NaN like it)."""
        return float(from_db(self.peak_db))

    @property
    def reason(self) -> str:
        """Which sub-systems are not internally stable (empty when all are)."""
        return describe_unstable(self.unstable_subsystems)

    def to_dict(self) -> dict[str, Any]:
        """Scalars only, JSON-ready (NaN figures become None)."""
        return {**self.topology.to_dict(), "p": self.p,
                "peak_db": json_number(self.peak_db), "peak_frequency": json_number(self.peak_frequency),
                "string_stable": self.string_stable, "low_frequency_coefficient": json_number(self.low_frequency_coefficient),
                "tolerance_db": self.tolerance_db,
                "unstable_subsystems": {str(k): a for k, a in self.unstable_subsystems.items()},
                "reason": self.reason}

    def plot(self, ax: matplotlib.axes.Axes | None = None, **kwargs: Any) -> matplotlib.axes.Axes:
        """Magnitude versus frequency on a log axis, stable region shaded.

        Raises :class:`~symplatoon.errors.AnalysisError` when :attr:`unstable_subsystems` is not
        empty: such a flow has no magnitude curve to show.
        """
        from .plots import plot_magnitude

        if self.unstable_subsystems:
            raise AnalysisError(f"no magnitude to plot for {self.topology.label}, "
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
    >>> result = critical_penetration(Topology.msl(4))
    >>> round(result.critical, 3), result.grid_critical, result.monotone, result.reason
    (0.225, 0.3, True, '')
    >>> result.peak_db_at_critical, result.to_dict()["critical_penetration"] == result.critical
    (0.0, True)

    With HDVs that are not internally stable, only a flow without independent HDVs can be
    stable; under MSL that is p = 1 (every vehicle a CAV), and the reason says why:

    >>> from symplatoon.models import S, V, CarFollowingModel
    >>> setup = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
    >>> result = critical_penetration(Topology.msl(4), setup)
    >>> result.critical, result.unstable_subsystems.keys()
    (1.0, dict_keys(['hdv']))
    >>> result.reason
    'unstable below the critical rate: the independent HDV is not internally stable (spectral abscissa +1.45)'
    """

    topology: Topology
    critical: float | None
    grid_critical: float | None
    grid: tuple[float, ...]
    peak_db_at_critical: float | None
    monotone: bool
    resolution: float
    reason: str = ""
    unstable_subsystems: dict[SubsystemKey, float] = field(default_factory=dict)

    @property
    def mps(self) -> int:
        """The topology's maximum platoon size."""
        return self.topology.mps

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {**self.topology.to_dict(), "critical_penetration": self.critical,
                "grid_critical_penetration": self.grid_critical, "peak_db_at_critical": self.peak_db_at_critical,
                "monotone": self.monotone, "resolution": self.resolution, "grid": list(self.grid),
                "reason": self.reason,
                "unstable_subsystems": {str(k): a for k, a in self.unstable_subsystems.items()}}


class StringStabilityAnalysis:
    """Sub-system spectra of one topology, computed once and reused for every ``p`` (and ``M``).

    Parameters
    ----------
    topology : Topology
        A one-sided topology (MPF, MSL) covers every smaller maximum platoon size too:
        :meth:`at` takes ``mps <= topology.mps``.
    setup : TrafficSetup, optional
    frequency_grid : FrequencyGrid, optional
        Frequency grid, peak refinement and tolerance (the criterion's defaults, ``FrequencyGrid()``).
    spectra : SubsystemSpectra, optional
        Spectra to share with other analyses (they must hold this topology's sub-systems;
        their setup and frequency grid are used).

    Examples
    --------
    >>> analysis = StringStabilityAnalysis(Topology.msl(6))
    >>> analysis.at(0.3, 4).string_stable, analysis.at(0.2, 4).string_stable, analysis.at(0.2).string_stable
    (True, False, True)
    >>> StringStabilityAnalysis(Topology.mpf(4)).at(0.4).topology
    Topology(ahead=3, behind=0, cav_law='replace')
    """

    def __init__(self, topology: Topology, setup: TrafficSetup | None = None, *,
                 frequency_grid: FrequencyGrid | None = None, spectra: SubsystemSpectra | None = None) -> None:
        if not isinstance(topology, Topology):
            raise ParameterError(f"topology must be a Topology (e.g. Topology.msl(4)); got {topology!r}")
        self.topology = topology
        if spectra is None:
            spectra = SubsystemSpectra(TrafficSetup() if setup is None else setup, self.topology.subsystems(),
                                       frequency_grid)
        elif not isinstance(spectra, SubsystemSpectra):
            raise ParameterError(f"spectra must be SubsystemSpectra; got {type(spectra).__name__}")
        missing = [str(k) for k in self.topology.subsystems() if k not in spectra.models]
        if missing:
            raise ParameterError(f"spectra: expected the sub-systems of {self.topology.label}; missing {missing}")
        self.spectra = spectra
        self.setup = spectra.setup
        self.frequency_grid = spectra.frequency_grid
        self.omega = spectra.omega

    def resolve(self, mps: int | None = None) -> Topology:
        """The topology analyzed at maximum platoon size ``mps`` (None: the analysis's own)."""
        if mps is None:
            return self.topology
        topology = self.topology.resized(mps)
        if topology.mps > self.topology.mps:
            raise ParameterError(f"M must be <= {self.topology.mps} for this analysis; got {mps}")
        return topology

    def weights(self, p: float, mps: int | None = None) -> MixtureWeights:
        """The mixture weights (eq. 16 generalized, :meth:`Topology.weights`)."""
        return self.resolve(mps).weights(p)

    def at(self, p: float, mps: int | None = None, refine: bool = True, band: float = 0.0) -> StringStabilityResult:
        """Aggregate magnitude, peak and verdict at penetration ``p`` (and maximum platoon size ``mps``).

        ``band``: shift by that many Monte Carlo standard errors (see :meth:`SubsystemSpectra.evaluate`).
        """
        weights = self.weights(p, mps)
        ev = self.spectra.evaluate(self.spectra.weight_matrix([weights.table(self.setup.n_vehicles)]),
                                   refine=refine, band=band)
        omega, magnitude = self.omega, ev.magnitude_db[0]
        extra = ~np.isnan(ev.local_omega[0])
        if extra.any():
            omega = np.concatenate([omega, ev.local_omega[0, extra]])
            magnitude = np.concatenate([magnitude, ev.local_db[0, extra]])
            order = np.argsort(omega, kind="stable")
            omega, magnitude = omega[order], magnitude[order]
        return StringStabilityResult(
            topology=weights.topology, p=weights.p, omega=omega, magnitude_db=magnitude,
            peak_db=float(ev.peak_db[0]), peak_frequency=float(ev.peak_frequency[0]),
            low_frequency_coefficient=float(ev.low_frequency_coefficient[0]),
            string_stable=bool(ev.string_stable[0]), tolerance_db=self.frequency_grid.tolerance_db, weights=weights,
            unstable_subsystems=ev.unstable_subsystems[0])

    def is_string_stable(self, p: float, mps: int | None = None, band: float = 0.0) -> bool:
        """The verdict alone (:meth:`at`'s; the refinement runs only where it can change it)."""
        return bool(self.verdicts([p], mps, band)[0][0])

    def verdicts(self, rates: Sequence[float], mps: int | None = None,
                 band: float = 0.0) -> tuple[NDArray[np.bool_],
                                                                               tuple[dict[SubsystemKey, float], ...]]:
        """Verdicts at many rates in one evaluation, and the internally unstable sub-systems of each.

        Examples
        --------
        >>> StringStabilityAnalysis(Topology.msl(4)).verdicts([0.2, 0.3])[0].tolist()
        [False, True]
        """
        topology = self.resolve(mps)
        n = self.setup.n_vehicles
        ev = self.spectra.evaluate(self.spectra.weight_matrix([topology.weights(p).table(n) for p in rates]),
                                   refine="undecided", band=band)
        return ev.string_stable, ev.unstable_subsystems

    def critical_penetration(self, mps: int | None = None, grid: Sequence[float] = PAPER_GRID,
                             resolution: float = 1e-4, scan: int = 101, band: float = 0.0) -> CriticalPenetration:
        """Smallest ``p`` in [0, 1] with a string-stable flow (bisection to ``resolution``).

        The verdict is first scanned on ``scan`` equally spaced rates; bisection then runs
        between the last unstable and the first stable one. ``monotone`` tells whether the
        scan switched only once. ``band`` judges the magnitudes shifted by that many Monte
        Carlo standard errors (heterogeneous drivers, see :meth:`critical_band`).

        Examples
        --------
        >>> StringStabilityAnalysis(Topology.mpf(6)).critical_penetration(4).grid_critical
        0.4
        """
        topology = self.resolve(mps)
        resolution = real("resolution", resolution, low=0.0, low_open=True, high=0.5)
        grid = tuple(sorted(penetration(g, "grid value") for g in grid))
        scan_p = np.linspace(0.0, 1.0, integer("scan", scan, low=3))
        stable, culprits = self.verdicts(np.concatenate([scan_p, grid]), mps, band)
        verdicts = stable[:scan_p.size]
        unstable = {k: a for found in culprits[:scan_p.size] for k, a in found.items()}
        switches = int(np.count_nonzero(verdicts[1:] != verdicts[:-1]))
        monotone = switches <= 1 and (switches == 0 or not verdicts[0])
        grid_critical = next((g for g, ok in zip(grid, stable[scan_p.size:]) if ok), None)
        notes = [] if monotone else [
            f"verdict is not monotone in p ({switches} switches on a {scan}-point scan); "
            "critical is the first stable rate"]
        internal = describe_unstable(unstable)
        if not verdicts.any():
            reason = f"not string stable for any p in [0, 1] (scan of {scan} rates)" + (f": {internal}" if internal else "")
            return CriticalPenetration(topology, None, grid_critical, grid, None, monotone, resolution,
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
                if self.is_string_stable(mid, mps, band):
                    high = mid
                else:
                    low = mid
            critical = round(high, 10)
        return CriticalPenetration(topology, critical, grid_critical, grid, self.at(critical, mps, band=band).peak_db,
                                   monotone, resolution, "; ".join(notes), unstable)

    def critical_band(self, mps: int | None = None, sigmas: float = 2.0,
                      resolution: float = 1e-4) -> tuple[float | None, float | None]:
        """``(critical_penetration_low, critical_penetration_high)``: the confidence band of the critical rate.

        With Monte Carlo expectations (heterogeneous drivers whose platoons are sampled), the
        critical rates at which the aggregate magnitude and coefficient **minus** and **plus**
        ``sigmas`` standard errors become string stable (``low <= critical <= high`` when the
        verdicts are monotone). Without sampling both equal :meth:`critical_penetration`.

        Examples
        --------
        >>> from symplatoon.models.drivers import Uniform
        >>> setup = TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)}, max_nodes=9, samples=32)
        >>> low, high = StringStabilityAnalysis(Topology.msl(4), setup).critical_band(resolution=1e-3)
        >>> bool(0.0 < low < high < 1.0)
        True
        >>> StringStabilityAnalysis(Topology.msl(4)).critical_band(resolution=1e-3)
        (0.225625, 0.225625)
        """
        if not self.spectra.sampled:
            critical = self.critical_penetration(mps, resolution=resolution).critical
            return critical, critical
        sigmas = real("sigmas", sigmas, low=0.0)
        return (self.critical_penetration(mps, resolution=resolution, band=-sigmas).critical,
                self.critical_penetration(mps, resolution=resolution, band=sigmas).critical)


def string_stability(topology: Topology, p: float, setup: TrafficSetup | None = None, *,
                     frequency_grid: FrequencyGrid | None = None) -> StringStabilityResult:
    """One-shot :meth:`StringStabilityAnalysis.at`.

    Examples
    --------
    >>> result = string_stability(Topology.msl(6), 0.2)
    >>> result.string_stable, result.peak_frequency
    (True, 0.0)
    >>> string_stability(Topology.lcc(1, 2, "add"), 0.2).string_stable  # M = 4 too, the CAV one place further back
    False
    """
    return StringStabilityAnalysis(topology, setup, frequency_grid=frequency_grid).at(p)


def critical_penetration(topology: Topology, setup: TrafficSetup | None = None, *,
                         grid: Sequence[float] = PAPER_GRID, resolution: float = 1e-4,
                         frequency_grid: FrequencyGrid | None = None) -> CriticalPenetration:
    """One-shot :meth:`StringStabilityAnalysis.critical_penetration`.

    Examples
    --------
    >>> critical_penetration(Topology.cacc()).grid_critical
    0.5
    >>> critical_penetration(Topology.lcc(3, 0)).critical == critical_penetration(Topology.mpf(4)).critical
    True
    """
    return StringStabilityAnalysis(topology, setup, frequency_grid=frequency_grid).critical_penetration(
        grid=grid, resolution=resolution)
