"""Exact linear string stability of realizations: the product of a string's actual sub-systems.

Where the mean-field criterion (:mod:`symplatoon.criterion.stability`) weighs every sub-system kind by
its expected frequency, one realization (a CAV placement, decomposed by
:func:`symplatoon.traffic.composition.decompose`) has a head-to-tail transfer function that is exactly
the product of its sub-systems' transfer functions; :func:`monte_carlo_stability` samples
placements and compares their peaks with the mean-field verdict. Both use the one verdict rule
of :mod:`symplatoon.criterion.spectra`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import json_number, penetration
from ..errors import ParameterError
from ..linear.frequency import FrequencyGrid, from_db
from ..setup import TrafficSetup
from ..traffic.composition import Decomposition, decompose, random_placement
from ..traffic.topology import Topology
from .spectra import (
    Segment,
    SubsystemKey,
    SubsystemSpectra,
    describe_unstable,
    subsystem_model,
)
from .stability import StringStabilityAnalysis, StringStabilityResult

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes

__all__ = ["segment_models", "string_frequency_response", "RealizationStability", "string_stability_of", "MonteCarloStability",
           "monte_carlo_stability"]


def _decomposition(value: object) -> Decomposition:
    if not isinstance(value, Decomposition):
        raise ParameterError(f"decomposition must be a Decomposition (see decompose()); got {type(value).__name__}")
    return value


def segment_models(decomposition: Decomposition, setup: TrafficSetup,
                   hdv_parameters: Mapping[str, ArrayLike]) -> dict[Segment, Any]:
    """Every sub-system of the string with its own HDVs' parameters (vehicles 1..N), front to back.

    ``hdv_parameters`` maps parameter names of ``setup.hdv`` to arrays of shape ``(N,)``
    (the entries at CAVs do not enter any model, but every entry must be an admissible value of
    the parameter: all N drivers are linearized); the CAVs stay nominal, and so do the platoon gains unless
    ``setup.drivers`` asks for ``gains="per-realization"`` (then each platoon's design runs on
    the plant of its own HDVs). With delays on the setup, every sub-system is its delayed model.

    Examples
    --------
    >>> d = decompose([0, 1, 0, 0], Topology.msl(3))
    >>> models = segment_models(d, TrafficSetup(), {"alpha": [0.5, 0.6, 0.7, 0.8]})
    >>> [str(segment) for segment in models]
    ['hdv@1', '0C2+@2']
    >>> from symplatoon.traffic.topology import Platoon
    >>> platoon = models[Segment(2, Platoon(0, 2, "add"))]
    >>> round(float(platoon.A[5, 4] / platoon.A[3, 2]), 12)  # alpha1 of vehicle 4 over that of vehicle 3
    1.142857142857
    """
    from ..models.vectorized import VectorLinearizer
    from .expectation import member_response, realization_gain

    decomposition = _decomposition(decomposition)
    n = decomposition.n_vehicles
    arrays = {name: np.asarray(value, dtype=float) for name, value in hdv_parameters.items()}
    wrong = {name: a.shape for name, a in arrays.items() if a.shape != (n,)}
    if wrong:
        raise ParameterError(f"hdv_parameters must be arrays of shape ({n},) (one value per vehicle 1..N); got {wrong}")
    lins = VectorLinearizer(setup.hdv).linearize(setup.v_eq, **arrays)
    per_realization = setup.drivers is not None and setup.drivers.gains == "per-realization"
    nominal = dataclasses.replace(setup, drivers=None)
    models: dict[Segment, Any] = {}
    gains: dict[SubsystemKey, Any] = {}
    for first, key in decomposition.subsystems():
        if key == "cav":
            models[Segment(first, key)] = subsystem_model(nominal, key)
            continue
        if key == "hdv":
            members = [lins.at(first - 1)]
        else:
            members = [lins.at(first - 1 + i) for i in range(key.size) if i != key.cav_index]
            if per_realization:
                gains[key] = realization_gain(nominal, key, members)
            elif key not in gains:
                gains[key] = realization_gain(nominal, key)
        models[Segment(first, key)] = member_response(nominal, key, members, gains.get(key))
    return models


def string_frequency_response(decomposition: Decomposition, omega: ArrayLike,
                              setup: TrafficSetup | None = None, *,
                              hdv_parameters: Mapping[str, ArrayLike] | None = None) -> NDArray[np.complex128]:
    """Head-to-tail ``v~_N / v~_0`` at ``j omega``: the product of the actual sub-systems.

    With ``hdv_parameters`` (per-vehicle arrays, see :func:`segment_models`) every HDV has its
    own parameters.

    Examples
    --------
    >>> d = decompose([0, 1, 0, 0, 1], Topology.msl(3))
    >>> g = string_frequency_response(d, [0.0, 0.3])
    >>> round(float(abs(g[0])), 12)
    1.0
    >>> g = string_frequency_response(d, [0.0, 0.3], hdv_parameters={"alpha": [0.6] * 5})
    >>> round(float(abs(g[0])), 12)
    1.0
    """
    setup = TrafficSetup() if setup is None else setup
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    response = np.ones(omega.size, dtype=complex)
    if hdv_parameters is not None:
        for model in segment_models(decomposition, setup, hdv_parameters).values():
            response *= model.frequency_response(omega)
        return response
    if setup.drivers is not None and not setup.drivers.nominal:
        raise ParameterError("a setup with drivers has no single frequency response; pass hdv_parameters "
                             "(e.g. setup.drivers.draw(N))")
    for key, count in _decomposition(decomposition).counts().items():
        if count:
            response *= subsystem_model(setup, key).frequency_response(omega) ** count
    return response


@dataclass(frozen=True)
class RealizationStability:
    """Aggregate magnitude of one realization's string and its verdict (same rule as the mean-field one).

    Attributes
    ----------
    topology : Topology
    counts : dict
        Sub-system counts of the realization.
    omega, magnitude_db : ndarray
        ``20 log10 |prod_k G_k(j w)|`` on the setup's grid.
    peak_db, peak_frequency : float
        Supremum in dB (0 dB at w -> 0 included) and where it sits, refined near the grid maximum;
        :attr:`peak_magnitude` is the same as a magnitude.
    low_frequency_coefficient : float
        ``sum_k n_k c_k`` (the sign of the curvature of ``|G|^2`` at w = 0).
    string_stable : bool
        Every sub-system present is internally stable, ``low_frequency_coefficient <= 0`` and
        ``peak_db <= tolerance_db``.
    unstable_subsystems : dict
        Sub-systems present in the string that are not internally stable, mapped to their
        spectral abscissae; the string is then unstable, and the magnitudes, the peak and the
        coefficient are NaN.

    Examples
    --------
    One CAV in every group of four vehicles, placed so that each topology forms 25 full
    platoons of size 4: the MSL string is string stable, the MPF string is not (with M = 4,
    MPF needs about 40 % of CAVs, see :func:`~symplatoon.criterion.stability.critical_penetration`):

    >>> setup = TrafficSetup()
    >>> msl = string_stability_of(decompose([1, 0, 0, 0] * 25, Topology.msl(4)), setup)
    >>> msl.to_dict()["counts"], msl.string_stable, msl.peak_db
    ({'hdv': 0, 'cav': 0, '0C1+': 0, '0C2+': 0, '0C3+': 25}, True, 0.0)
    >>> mpf = string_stability_of(decompose([0, 0, 0, 1] * 25, Topology.mpf(4)), setup)
    >>> mpf.to_dict()["counts"], mpf.string_stable, round(mpf.peak_db, 3), round(mpf.peak_frequency, 3)
    ({'hdv': 0, 'cav': 0, '1C0': 0, '2C0': 0, '3C0': 25}, False, 0.262, 0.154)

    With an HDV law that is itself unstable, a string holding one independent HDV is
    unstable, and one in which every HDV rides in an MSL platoon is judged on its magnitudes:

    >>> from symplatoon.models import S, V, CarFollowingModel
    >>> repelled = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
    >>> one_free = string_stability_of(decompose([0, 1, 0, 0, 0], Topology.msl(4)), repelled)
    >>> one_free.string_stable, one_free.reason
    (False, 'the independent HDV is not internally stable (spectral abscissa +1.45)')
    >>> string_stability_of(decompose([1, 0, 0, 0], Topology.msl(4)), repelled).unstable_subsystems
    {}
    """

    topology: Topology
    counts: dict[SubsystemKey, int]
    omega: NDArray[np.float64] = field(repr=False)
    magnitude_db: NDArray[np.float64] = field(repr=False)
    peak_db: float
    peak_frequency: float
    low_frequency_coefficient: float
    string_stable: bool
    tolerance_db: float
    unstable_subsystems: dict[SubsystemKey, float] = field(default_factory=dict)

    @property
    def peak_magnitude(self) -> float:
        """:attr:`peak_db` as a magnitude, ``10^(peak_db / 20)`` (NaN like it)."""
        return float(from_db(self.peak_db))

    @property
    def reason(self) -> str:
        """Which sub-systems are not internally stable (empty when all are)."""
        return describe_unstable(self.unstable_subsystems)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready scalars (NaN figures become None)."""
        return {**self.topology.to_dict(), "counts": {str(k): v for k, v in self.counts.items()},
                "peak_db": json_number(self.peak_db), "peak_frequency": json_number(self.peak_frequency),
                "string_stable": self.string_stable,
                "low_frequency_coefficient": json_number(self.low_frequency_coefficient),
                "tolerance_db": self.tolerance_db,
                "unstable_subsystems": {str(k): a for k, a in self.unstable_subsystems.items()}, "reason": self.reason}


def string_stability_of(decomposition: Decomposition, setup: TrafficSetup | None = None, *,
                        frequency_grid: FrequencyGrid | None = None,
                        hdv_parameters: Mapping[str, ArrayLike] | None = None) -> RealizationStability:
    """Exact linear string stability of one realization (product of its sub-systems, not eq. 15).

    ``hdv_parameters``: per-vehicle parameter arrays of shape ``(N,)`` (vehicles 1..N; CAV
    entries unused but checked), e.g. the DeeP-LCC set; every sub-system then uses its own HDVs'
    linearizations (:func:`segment_models`) and ``unstable_subsystems`` is keyed by
    :class:`~symplatoon.criterion.spectra.Segment`. Without it, a setup with drivers gives the
    expectation over the drivers of this placement.

    Examples
    --------
    >>> cav = random_placement(100, 0.3, seed=0)
    >>> result = string_stability_of(decompose(cav, Topology.msl(6)))
    >>> result.peak_db >= 0.0
    True
    """
    decomposition = _decomposition(decomposition)
    setup = TrafficSetup() if setup is None else setup
    counts = decomposition.counts()
    if hdv_parameters is None:
        spectra = SubsystemSpectra(setup, decomposition.topology.subsystems(), frequency_grid)
        ev = spectra.evaluate(spectra.weight_matrix([counts]))
    else:
        models = segment_models(decomposition, setup, hdv_parameters)
        spectra = SubsystemSpectra(setup, (), frequency_grid, models=models)
        ev = spectra.evaluate(np.ones((1, len(models))))
    return RealizationStability(decomposition.topology, counts, spectra.omega, ev.magnitude_db[0],
                                float(ev.peak_db[0]), float(ev.peak_frequency[0]),
                                float(ev.low_frequency_coefficient[0]), bool(ev.string_stable[0]),
                                spectra.frequency_grid.tolerance_db, ev.unstable_subsystems[0])


@dataclass(frozen=True)
class MonteCarloStability:
    """Distribution over random placements of the exact peak, next to the mean-field (eq. 15-16) verdict.

    Attributes
    ----------
    peaks_db : ndarray, shape (R,)
        Peak of every realization's aggregate magnitude.
    peak_frequencies : ndarray, shape (R,)
    string_stable : ndarray of bool, shape (R,)
        Every realization's verdict.
    mean_field : StringStabilityResult
        The mean-field criterion at the same ``p``, ``M`` and ``N``.

    Examples
    --------
    Just above the mean-field critical rate of MSL with M = 4 (about 0.225), a fifth of the
    placements of 1000 vehicles are still string unstable:

    >>> mc = monte_carlo_stability(Topology.msl(4), 0.23, placements=40, seed=0)
    >>> mc.n_vehicles, mc.peaks_db.shape, mc.mean_field.string_stable, mc.string_stable_fraction
    (1000, (40,), True, 0.8)
    >>> round(mc.to_dict()["peak_db_q95"], 3)
    0.036
    """

    topology: Topology
    p: float
    n_vehicles: int
    peaks_db: NDArray[np.float64] = field(repr=False)
    peak_frequencies: NDArray[np.float64] = field(repr=False)
    string_stable: NDArray[np.bool_] = field(repr=False)
    mean_field: StringStabilityResult = field(repr=False)

    @property
    def string_stable_fraction(self) -> float:
        """Share of the realizations that are string stable."""
        return float(np.mean(self.string_stable))

    def to_dict(self) -> dict[str, Any]:
        """Summary statistics (JSON-ready)."""
        q = np.quantile(self.peaks_db, [0.05, 0.5, 0.95])
        return {**self.topology.to_dict(), "p": self.p, "n_vehicles": self.n_vehicles,
                "placements": int(self.peaks_db.size), "string_stable_fraction": self.string_stable_fraction,
                "peak_db_mean": float(self.peaks_db.mean()), "peak_db_q05": float(q[0]),
                "peak_db_median": float(q[1]), "peak_db_q95": float(q[2]),
                "mean_field_peak_db": self.mean_field.peak_db,
                "mean_field_string_stable": self.mean_field.string_stable}

    def plot(self, ax: matplotlib.axes.Axes | None = None) -> matplotlib.axes.Axes:
        """Histogram of the peaks with the mean-field peak marked."""
        import matplotlib.pyplot as plt

        ax = plt.subplots()[1] if ax is None else ax
        ax.hist(self.peaks_db, bins=30, color="0.6")
        ax.axvline(self.mean_field.peak_db, color="C3", label="mean field (eq. 15-16)")
        ax.set(xlabel="peak of the head-to-tail magnitude (dB)", ylabel="placements",
               title=f"{self.topology.label}, p = {self.p:g}, N = {self.n_vehicles}")
        ax.legend()
        return ax


def monte_carlo_stability(topology: Topology, p: float, *, placements: int, seed: int | np.random.Generator,
                          setup: TrafficSetup | None = None, frequency_grid: FrequencyGrid | None = None,
                          method: Literal["count", "bernoulli"] = "count") -> MonteCarloStability:
    """Exact peaks of ``placements`` random realizations of ``N = setup.n_vehicles`` vehicles.

    Examples
    --------
    >>> mc = monte_carlo_stability(Topology.msl(6), 0.2, placements=50, seed=0)
    >>> mc.peaks_db.shape, mc.mean_field.string_stable
    ((50,), True)
    """
    setup = TrafficSetup() if setup is None else setup
    analysis = StringStabilityAnalysis(topology, setup, frequency_grid=frequency_grid)
    cav = random_placement(setup.n_vehicles, p, seed=seed, n_runs=placements, method=method)
    spectra = analysis.spectra
    ev = spectra.evaluate(spectra.weight_matrix([decompose(row, topology).counts() for row in cav]))
    return MonteCarloStability(topology, penetration(p), setup.n_vehicles, ev.peak_db, ev.peak_frequency,
                               ev.string_stable, analysis.at(p))
